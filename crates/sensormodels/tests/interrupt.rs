//! Every long entry point of the core stops with `Error::Interrupted` under a raised flag, and
//! gives its usual answer under a lowered one (the checks change nothing else).

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use sensormodels::geometry::Pose2;
use sensormodels::grid::{Grid, GridSpec};
use sensormodels::interrupt::run_under;
use sensormodels::matching::correlative::{Pyramid, Window};
use sensormodels::matching::{match_scan, Search};
use sensormodels::models::beam::table::BeamTable;
use sensormodels::models::beam::{self, em, BeamParams, Density, MaxRange};
use sensormodels::models::landmark::{self, Features, LandmarkNoise};
use sensormodels::models::likelihood_field::{
    nav2, FieldParams, LikelihoodField, OffMapPoint, UnknownSpace,
};
use sensormodels::models::map_matching;
use sensormodels::raycast::cddt::Cddt;
use sensormodels::raycast::exact::Exact;
use sensormodels::raycast::lut::Lut;
use sensormodels::raycast::{cast_poses, cast_rays, Obstacles, OffMap, Unknown};
use sensormodels::sonar::{cone::Cone, inverse, table::ConeTable};
use sensormodels::{mapping, sonar, Error, Result};

/// `f` under a raised flag must be interrupted; under a lowered one it must equal `f` alone.
fn check<T: PartialEq + std::fmt::Debug>(name: &str, f: impl Fn() -> Result<T>) {
    let raised = run_under(Arc::new(AtomicBool::new(true)), &f);
    assert_eq!(
        raised.err(),
        Some(Error::Interrupted),
        "{name}: not interrupted"
    );
    let lowered = run_under(Arc::new(AtomicBool::new(false)), &f);
    assert_eq!(lowered, f(), "{name}: a lowered flag changed the answer");
    assert!(f().is_ok(), "{name}: fails without a flag");
}

/// A 20 x 20 room of 0.1 m cells walled on its border, a pillar in the middle.
fn room() -> Grid {
    let (w, h) = (20, 20);
    let codes: Vec<u8> = (0..w * h)
        .map(|k| {
            let (i, j) = (k % w, k / w);
            let wall = i == 0 || j == 0 || i == w - 1 || j == h - 1;
            let pillar = (9..11).contains(&i) && (9..11).contains(&j);
            u8::from(wall || pillar)
        })
        .collect();
    Grid::from_codes(GridSpec::new(w, h, 0.1, 0.0, 0.0).unwrap(), &codes).unwrap()
}

fn obstacles() -> Obstacles {
    Obstacles::new(&room(), 5.0, Unknown::Occupied, OffMap::MaxRange).unwrap()
}

fn beam_params() -> BeamParams {
    BeamParams {
        z_hit: 0.7,
        z_short: 0.1,
        z_max: 0.1,
        z_rand: 0.1,
        sigma_hit: 0.05,
        sigma_hit_slope: 0.0,
        lambda_short: 1.0,
        max_range: 5.0,
        max_mode: MaxRange::PointMass,
    }
}

fn field() -> LikelihoodField {
    let params = FieldParams {
        z_hit: 0.9,
        z_rand: 0.1,
        sigma_hit: 0.1,
        sigma_hit_slope: 0.0,
        max_range: 5.0,
        max_distance: 1.0,
    };
    LikelihoodField::new(&room(), params, UnknownSpace::Free, OffMapPoint::Far).unwrap()
}

const POSES: [f64; 6] = [0.5, 0.5, 0.3, 1.4, 1.5, -2.0];
const ANGLES: [f64; 4] = [-1.5, -0.5, 0.5, 1.5];

#[test]
fn ray_casting_and_its_tables() {
    let exact = Exact::new(obstacles());
    check("cast_poses", || {
        let mut out = vec![0.0; 8];
        cast_poses(&exact, &POSES, &ANGLES, Pose2::new(0.0, 0.0, 0.0), &mut out).map(|_| out)
    });
    check("cast_rays", || {
        let mut out = vec![0.0; 2];
        cast_rays(&exact, &POSES, &mut out).map(|_| out)
    });
    let ranges = |caster: &dyn sensormodels::raycast::RayCast| {
        let mut out = vec![0.0; 2];
        cast_rays(caster, &POSES, &mut out).map(|_| out)
    };
    check("Lut::new", || {
        Lut::new(obstacles(), 16, 1 << 30).and_then(|t| ranges(&t))
    });
    check("Cddt::new", || {
        Cddt::new(obstacles(), 16, false, 1 << 30).and_then(|t| ranges(&t))
    });
}

#[test]
fn the_beam_model() {
    let p = beam_params();
    let (z, z_exp) = ([0.5, 1.0, 5.0, 2.0], [0.5, 0.9, 3.0, 4.0]);
    check("logpdf_many", || {
        let mut out = vec![0.0; 4];
        beam::logpdf_many(&p, &z, &z_exp, &mut out).map(|_| out)
    });
    check("log_components_many", || {
        let mut out = vec![0.0; 16];
        beam::log_components_many(&p, &z, &z_exp, &mut out).map(|_| out)
    });
    check("em::fit", || {
        em::fit(&z, &z_exp, p, 5, 0.0, false).map(|f| (f.params, f.trace))
    });
    check("BeamTable::new", || {
        BeamTable::new(&p, 0.1, 1 << 30).map(|t| t.lookup(t.key(1.0), 1.1))
    });
    let exact = Exact::new(obstacles());
    let table = BeamTable::new(&p, 0.1, 1 << 30).unwrap();
    let lut = Lut::new(obstacles(), 16, 1 << 30).unwrap();
    let mount = Pose2::new(0.0, 0.0, 0.0);
    let cases: [(&str, Density, &dyn sensormodels::raycast::RayCast, bool); 3] = [
        ("independent", Density::Exact(&p), &exact, false),
        ("skipping", Density::Exact(&p), &exact, true),
        ("lut and table", Density::Table(&table), &lut, false),
    ];
    for (name, density, caster, skipping) in cases {
        let skip = skipping.then_some(beam::BeamSkip {
            distance: 0.5,
            threshold: 0.3,
            error_threshold: 0.9,
        });
        check(name, || {
            let mut out = vec![0.0; 2];
            let z = [1.0, 0.4, 2.0, 0.7];
            beam::scan_log_likelihood(density, caster, &POSES, mount, &ANGLES, &z, skip, &mut out)
                .map(|used| (used, out))
        });
    }
}

#[test]
fn the_likelihood_field_and_matching() {
    let (grid, f) = (room(), field());
    let params = *f.params();
    check("LikelihoodField::new", || {
        LikelihoodField::new(&grid, params, UnknownSpace::Free, OffMapPoint::Far)
            .map(|f| f.distance().to_vec())
    });
    let mount = Pose2::new(0.0, 0.0, 0.0);
    let z = [1.0, 0.4, 2.0, 0.7];
    check("score", || {
        let points = f.scan_points(&ANGLES, &z)?;
        let mut out = vec![0.0; 2];
        f.score(&points, &POSES, mount, &mut out).map(|_| out)
    });
    check("nav2_weights", || {
        let mut out = vec![0.0; 2];
        nav2::nav2_weights(&f, &POSES, mount, &ANGLES, &z, 4, &mut out).map(|_| out)
    });
    let pyramid = Pyramid::new(&f, 3);
    for exhaustive in [false, true] {
        check("match_scan", || {
            let points = f.scan_points(&ANGLES, &z)?;
            let search = Search {
                window: Window {
                    linear: 0.3,
                    angular: 0.2,
                    angular_step: 0.05,
                },
                exhaustive,
                iterations: 0,
            };
            match_scan(
                &f,
                &pyramid,
                &points,
                Pose2::new(1.0, 1.0, 0.2),
                mount,
                &search,
            )
            .map(|m| (m.coarse, m.candidates))
        });
    }
}

#[test]
fn sonar_mapping_and_map_matching() {
    let cone = Cone::new(obstacles(), 0.3, None).unwrap();
    let mounts = [0.0, 0.0, 0.0, 0.1, 0.0, 1.0];
    check("cast_ring", || {
        let mut out = vec![0.0; 4];
        sonar::cast_ring(&cone, &POSES, &mounts, &mut out).map(|_| out)
    });
    check("echo_rays", || {
        let mut out = vec![0.0; 6];
        sonar::echo_rays(&cone, &POSES, &mut out).map(|_| out)
    });
    let p = beam_params();
    check("ring_log_likelihood", || {
        let mut out = vec![0.0; 2];
        sonar::ring_log_likelihood(
            Density::Exact(&p),
            &cone,
            &POSES,
            &mounts,
            &[1.0, 2.0],
            &mut out,
        )
        .map(|_| out)
    });
    check("ConeTable::new", || {
        ConeTable::new(cone.clone(), 8, 1 << 30).and_then(|t| {
            let mut out = vec![0.0; 2];
            cast_rays(&t, &POSES, &mut out).map(|_| out)
        })
    });
    let spec = *room().spec();
    let model = inverse::ConeInverse {
        l_occ: 0.9,
        l_free: -0.7,
        alpha: 0.1,
        beta: 0.3,
        z_max: 5.0,
    };
    check("accumulate_cones", || {
        let mut cells = vec![0.0f32; spec.len()];
        inverse::accumulate_cones(&mut cells, &spec, &POSES, &[1.0, 0.5], &model).map(|c| {
            let total: f32 = cells.iter().sum();
            (c.hits, total)
        })
    });
    let scans = mapping::ScanBatch {
        ranges: &[1.0, 0.4, 2.0, 0.7, 1.0, 0.4, 2.0, 0.7],
        angles: &ANGLES,
        poses: &POSES,
        sensor_pose: Pose2::new(0.0, 0.0, 0.0),
    };
    let inverse_model = mapping::InverseSensorModel {
        log_odds_occupied: 0.9,
        log_odds_free: -0.4,
        range_min: 0.0,
        range_max: 5.0,
        clear_range: 5.0,
    };
    check("accumulate_scans", || {
        let mut cells = vec![0.0f32; spec.len()];
        mapping::accumulate_scans(&mut cells, &spec, &scans, &inverse_model).map(|_| cells)
    });
    let global: Vec<f64> = (0..spec.len()).map(|k| (k % 7) as f64 / 7.0).collect();
    let local = [0.1, 0.1, 0.9, 0.3, 0.2, 0.1, 0.5, 0.5, 0.6];
    check("map_matching::correlations", || {
        let mut out = vec![0.0; 4];
        map_matching::correlations(&global, &spec, &local, &POSES, &mut out).map(|_| out)
    });
    let noise = LandmarkNoise {
        sigma_range: Some(0.1),
        sigma_bearing: Some(0.05),
        sigma_signature: None,
        range_calibration: (1.0, 0.0),
    };
    let features = Features {
        values: &[1.2, 0.3, 0.0, 0.0, 0.8, -0.4, 0.0, 1.0],
        covariance: None,
    };
    let landmarks = [1.0, 1.5, 0.0, 1.8, 0.2, 0.0];
    check("landmark::log_likelihood", || {
        let mut out = vec![0.0; 2];
        landmark::log_likelihood(
            &noise,
            &landmarks,
            features,
            &POSES,
            mount(),
            false,
            &mut out,
        )
        .map(|_| out)
    });
}

fn mount() -> Pose2 {
    Pose2::new(0.0, 0.0, 0.0)
}
