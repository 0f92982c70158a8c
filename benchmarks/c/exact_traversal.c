/* The plain C exact traversal the ray casters are measured against: Amanatides & Woo (1987),
 * one ray at a time, scalar, in grid units (a cell is 1; rays as gx, gy, theta). A ray that
 * starts in a blocked cell has range 0; one that leaves the map or passes max_t has max_t.
 * Written for the benchmarks (benchmarks/peers.py compiles it with gcc -O3 -march=native). */
#include <math.h>
#include <stdint.h>

static double cast(const uint8_t *blocked, long w, long h, double max_t, double gx, double gy,
                   double theta) {
    double dx = cos(theta), dy = sin(theta);
    long i = (long)floor(gx), j = (long)floor(gy);
    if (i < 0 || j < 0 || i >= w || j >= h) return max_t;
    if (blocked[j * w + i]) return 0.0;
    long si = dx > 0 ? 1 : -1, sj = dy > 0 ? 1 : -1;
    double tdx = dx != 0 ? fabs(1.0 / dx) : INFINITY, tdy = dy != 0 ? fabs(1.0 / dy) : INFINITY;
    double tx = dx > 0 ? (i + 1 - gx) * tdx : dx < 0 ? (gx - i) * tdx : INFINITY;
    double ty = dy > 0 ? (j + 1 - gy) * tdy : dy < 0 ? (gy - j) * tdy : INFINITY;
    for (;;) {
        double t;
        if (tx <= ty) { t = tx; tx += tdx; i += si; } else { t = ty; ty += tdy; j += sj; }
        if (t >= max_t || i < 0 || j < 0 || i >= w || j >= h) return max_t;
        if (blocked[j * w + i]) return t;
    }
}

void cast_many(const uint8_t *blocked, long w, long h, double max_t, const double *rays,
               double *out, long n) {
    for (long k = 0; k < n; ++k) out[k] = cast(blocked, w, h, max_t, rays[3 * k], rays[3 * k + 1], rays[3 * k + 2]);
}
