//! The string options of the Python API, parsed once each, with one vocabulary per option: a
//! wrong value is an `InvalidArgumentError` naming the option and the values it takes.

use sensormodels::models::likelihood_field::{OffMapPoint, UnknownSpace};
use sensormodels::raycast::{OffMap, Unknown};
use sensormodels::{Error, Frame, Result};

/// Looks `value` up in `table`; the error names `option` and every allowed value.
fn parse<T: Copy>(option: &str, value: &str, table: &[(&str, T)]) -> Result<T> {
    table
        .iter()
        .find(|(name, _)| *name == value)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<String> = table.iter().map(|(n, _)| format!("'{n}'")).collect();
            Error::invalid(
                option,
                format!("{value:?}; expected one of {}", names.join(", ")),
            )
        })
}

/// `frame`: the frame of end points.
pub fn frame(value: &str) -> Result<Frame> {
    let table = [
        ("sensor", Frame::Sensor),
        ("robot", Frame::Robot),
        ("world", Frame::World),
    ];
    parse("frame", value, &table)
}

/// `unknown` of a ray caster: what an unknown cell does to a ray.
pub fn unknown_cells(value: &str) -> Result<Unknown> {
    parse(
        "unknown",
        value,
        &[("occupied", Unknown::Occupied), ("free", Unknown::Free)],
    )
}

/// `off_map` of a ray caster: what leaving the map does to a ray.
pub fn off_map_rays(value: &str) -> Result<OffMap> {
    parse(
        "off_map",
        value,
        &[("max_range", OffMap::MaxRange), ("hit", OffMap::Hit)],
    )
}

/// `unknown` of the likelihood field: how an end point in an unknown cell scores.
pub fn unknown_space(value: &str) -> Result<UnknownSpace> {
    parse(
        "unknown",
        value,
        &[
            ("free", UnknownSpace::Free),
            ("uniform", UnknownSpace::Uniform),
        ],
    )
}

/// `off_map` of the likelihood field: how an end point off the map scores.
pub fn off_map_points(value: &str) -> Result<OffMapPoint> {
    parse(
        "off_map",
        value,
        &[("far", OffMapPoint::Far), ("uniform", OffMapPoint::Uniform)],
    )
}

/// `beyond` of the sonar cone: what a ping with no echoing surface reads.
pub fn beyond(value: &str) -> Result<sensormodels::sonar::cone::Beyond> {
    use sensormodels::sonar::cone::Beyond;
    parse(
        "beyond",
        value,
        &[("lost", Beyond::Lost), ("bounce", Beyond::Bounce)],
    )
}
