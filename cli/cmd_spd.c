/*
 * cmd_spd.c - `rayfarm spd NAME [SIZE] [-o FILE]`: the scenes of Eric
 * Haines' Standard Procedural Databases (SPD), written as NFF.
 *
 * The SPD is a set of small programs, each writing one classic benchmark
 * scene at a "size factor" that sets its complexity. These are new
 * generators written from the published descriptions (the SPD Readme, the
 * NFF description, the comments and constants of the SPD 3.14 programs):
 * the same camera, lights, materials and geometry, so that the published
 * ray counts apply (docs/spd.md), and the same size factors:
 *
 *   balls   the "sphereflake": a sphere with 9 children of a third of its
 *           radius, recursively; sum of 9^k, k = 0..SIZE, spheres and a
 *           floor square; 3 lights                            (default 4)
 *   gears   SIZE^3 meshed gears of 36 teeth: two concave 144-vertex faces
 *           and 144 side quads each, every fifth one transmitting; a
 *           reflective ground square; 5 lights                (default 4)
 *   mount   a fractal mountain (midpoint displacement on a square grid,
 *           2 x 4^SIZE triangles) and a pyramid of 4 glass spheres;
 *           1 light                                           (default 6)
 *   rings   a pyramid of 1 + 4 + ... + SIZE^2 objects of 6 pentagonal
 *           rings, 30 cylinders and 30 spheres each, against a wall;
 *           3 lights                                          (default 7)
 *   shells  a Pickover sea shell: 180 x 2^SIZE + 1 overlapping spheres
 *           along a logarithmic spiral; 1 light               (default 5)
 *   tree    an Aono-Kunii tree: 2^(SIZE+1) - 1 branches, a cone and a
 *           sphere each, over a square field; 7 lights        (default 11)
 *
 * Output is deterministic: the same bytes for the same arguments. The only
 * pseudo-random numbers (the mountain's heights) come from the SPD's own
 * generator, integer hashing of the grid position and a small linear
 * congruential generator turned Gaussian (polar Box-Muller), never from
 * rand(). Numbers are written with %g, as the SPD writes them.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/fileio.h"
#include "base/opt.h"
#include "cli.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- geometry in the SPD's conventions --------------------------------------
 *
 * Points are row vectors transformed as p' = p M by 4 x 4 matrices (the
 * last row is the translation), and matrices compose as A B = "A, then
 * B". Rotations turn counter-clockwise by angle (radians) about their axis
 * in a right-handed frame. Sums are taken in the SPD's order, so that
 * the printed digits are the ones its programs print. */

typedef struct pt4 {
    double x, y, z, w; /* position; w: radius (spheres, cone ends) */
} pt4;

typedef struct mat4 {
    double m[4][4];
} mat4;

static mat4 mat_identity(void)
{
    mat4 r;
    memset(&r, 0, sizeof r);
    for (int i = 0; i < 4; i++)
        r.m[i][i] = 1.0;
    return r;
}

/* Rotation about the x (0), y (1) or z (2) axis. */
static mat4 mat_rotate(int axis, double angle)
{
    mat4 r;
    memset(&r, 0, sizeof r);
    double c = cos(angle), s = sin(angle);
    int a = (axis + 1) % 3, b = (axis + 2) % 3; /* the plane turned: (y,z), (z,x), (x,y) */
    r.m[axis][axis] = 1.0;
    r.m[a][a] = c;
    r.m[b][b] = c;
    r.m[a][b] = s;
    r.m[b][a] = -s;
    r.m[3][3] = 1.0;
    return r;
}

/* Rotation about the unit axis (ax, ay, az). */
static mat4 mat_rotate_axis(double ax, double ay, double az, double angle)
{
    double c = cos(angle), s = sin(angle), t = 1.0 - c;
    mat4 r;
    memset(&r, 0, sizeof r);
    r.m[0][0] = ax * ax + (1.0 - ax * ax) * c;
    r.m[0][1] = ax * ay * t + az * s;
    r.m[0][2] = ax * az * t - ay * s;
    r.m[1][0] = ax * ay * t - az * s;
    r.m[1][1] = ay * ay + (1.0 - ay * ay) * c;
    r.m[1][2] = ay * az * t + ax * s;
    r.m[2][0] = ax * az * t + ay * s;
    r.m[2][1] = ay * az * t - ax * s;
    r.m[2][2] = az * az + (1.0 - az * az) * c;
    r.m[3][3] = 1.0;
    return r;
}

static mat4 mat_mul(const mat4 *a, const mat4 *b)
{
    mat4 r;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            r.m[i][j] = a->m[i][0] * b->m[0][j] + a->m[i][1] * b->m[1][j] +
                        a->m[i][2] * b->m[2][j] + a->m[i][3] * b->m[3][j];
    return r;
}

/* p M for a direction (no translation); w is kept. */
static pt4 xf_vector(pt4 p, const mat4 *m)
{
    pt4 r = p;
    r.x = p.x * m->m[0][0] + p.y * m->m[1][0] + p.z * m->m[2][0];
    r.y = p.x * m->m[0][1] + p.y * m->m[1][1] + p.z * m->m[2][1];
    r.z = p.x * m->m[0][2] + p.y * m->m[1][2] + p.z * m->m[2][2];
    return r;
}

/* p M for a point (with translation); w is kept. */
static pt4 xf_point(pt4 p, const mat4 *m)
{
    pt4 r = p;
    r.x = p.x * m->m[0][0] + p.y * m->m[1][0] + p.z * m->m[2][0] + m->m[3][0];
    r.y = p.x * m->m[0][1] + p.y * m->m[1][1] + p.z * m->m[2][1] + m->m[3][1];
    r.z = p.x * m->m[0][2] + p.y * m->m[1][2] + p.z * m->m[2][2] + m->m[3][2];
    return r;
}

static pt4 p4(double x, double y, double z, double w)
{
    pt4 r = {x, y, z, w};
    return r;
}

static pt4 p4_add(pt4 a, pt4 b) { return p4(a.x + b.x, a.y + b.y, a.z + b.z, a.w); }

/* a / |a| (x, y, z; w kept), unchanged when a is 0. */
static pt4 p4_norm(pt4 a)
{
    double d = sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
    if (d > 0) {
        a.x /= d;
        a.y /= d;
        a.z /= d;
    }
    return a;
}

/* ---- NFF records ------------------------------------------------------------ */

static void nff_view(FILE *f, pt4 from, pt4 at, pt4 up, double angle, double hither, int res)
{
    fprintf(f, "v\nfrom %g %g %g\nat %g %g %g\nup %g %g %g\nangle %g\nhither %g\n"
               "resolution %d %d\n",
            from.x, from.y, from.z, at.x, at.y, at.z, up.x, up.y, up.z, angle, hither, res, res);
}

/* The SPD's sky blue, the background of most of its scenes. */
static void nff_sky(FILE *f) { fprintf(f, "b 0.078 0.361 0.753\n"); }

static void nff_light(FILE *f, double x, double y, double z)
{
    fprintf(f, "l %g %g %g\n", x, y, z);
}

/* Material: colour, diffuse kd, reflected ks, a highlight that falls to
 * half its strength ang degrees off the mirror direction (written as the
 * Phong exponent log(1/2) / log(cos ang); 100000 for ang <= 0, 1 from 90
 * degrees on), transmitted kt, index of refraction ior. */
static void nff_material(FILE *f, double r, double g, double b, double kd, double ks, double ang,
                         double kt, double ior)
{
    double a = M_PI * ang / 180.0, phong;
    if (a <= 0.0)
        phong = 100000.0;
    else if (a >= M_PI / 2.0)
        phong = 1.0;
    else
        phong = log(0.5) / log(cos(a));
    fprintf(f, "f %g %g %g %g %g %g %g %g\n", r, g, b, kd, ks, phong, kt, ior);
}

static void nff_sphere(FILE *f, pt4 c) { fprintf(f, "s %g %g %g %g\n", c.x, c.y, c.z, c.w); }

static void nff_cone(FILE *f, pt4 base, pt4 apex)
{
    fprintf(f, "c %g %g %g %g %g %g %g %g\n", base.x, base.y, base.z, base.w, apex.x, apex.y,
            apex.z, apex.w);
}

static void nff_polygon(FILE *f, int n, const pt4 *v)
{
    fprintf(f, "p %d\n", n);
    for (int i = 0; i < n; i++)
        fprintf(f, "%g %g %g\n", v[i].x, v[i].y, v[i].z);
}

/* ---- balls: the sphereflake --------------------------------------------------- */

/* Directions of the 9 children around the +z axis: three trios, each
 * tilted down from the equator and turned by 120 degrees. */
static void balls_children(pt4 dirs[9])
{
    double d = 1.0 / sqrt(2.0);
    pt4 trio[3] = {p4(d, d, 0, 0), p4(d, 0, -d, 0), p4(0, d, -d, 0)};
    pt4 axis = p4_norm(p4(1, -1, 0, 0));
    mat4 tilt = mat_rotate_axis(axis.x, axis.y, axis.z, asin(2.0 / sqrt(6.0)));
    for (int i = 0; i < 3; i++)
        trio[i] = xf_vector(trio[i], &tilt);
    for (int set = 0; set < 3; set++) {
        mat4 turn = mat_rotate(2, set * 2.0 * M_PI / 3.0);
        for (int i = 0; i < 3; i++)
            dirs[set * 3 + i] = xf_vector(trio[i], &turn);
    }
}

/* A sphere (c.w its radius), then its 9 children along dir (dir.w: the
 * children's radius over their parent's), depth levels down. */
static void balls_grow(FILE *f, const pt4 dirs[9], int depth, pt4 c, pt4 dir)
{
    nff_sphere(f, c);
    if (depth <= 0)
        return;
    /* The rotation that turns +z onto dir: the identity or a half turn
     * about y when dir is +-z to within rounding, else about z x dir. (The
     * SPD tests dir.z against +-1 exactly; a dir.z one ulp inside -1 then
     * meets a zero axis, and the matrix degenerates to a point reflection
     * that mirrors the subtree. These rounding-level cases are decided as
     * the published balls.nff has them.) */
    const double near = 1e-12;
    mat4 mx;
    if (dir.z >= 1.0 - near) {
        mx = mat_identity();
    } else if (dir.z <= -1.0 + near) {
        mx = mat_rotate(1, M_PI);
    } else {
        pt4 axis = p4_norm(p4(-dir.y, dir.x, 0, 0));
        mx = mat_rotate_axis(axis.x, axis.y, axis.z, acos(dir.z));
    }
    double scale = c.w * (1.0 + dir.w);
    for (int i = 0; i < 9; i++) {
        pt4 k = xf_vector(dirs[i], &mx);
        k.x = k.x * scale + c.x;
        k.y = k.y * scale + c.y;
        k.z = k.z * scale + c.z;
        k.w = c.w * dir.w;
        pt4 kd = p4((k.x - c.x) / scale, (k.y - c.y) / scale, (k.z - c.z) / scale, dir.w);
        balls_grow(f, dirs, depth - 1, k, kd);
    }
}

static void gen_balls(FILE *f, int size)
{
    nff_sky(f);
    nff_view(f, p4(2.1, 1.3, 1.7, 0), p4(0, 0, 0, 0), p4(0, 0, 1, 0), 45, 0.01, 512);
    nff_light(f, 4, 3, 2);
    nff_light(f, 1, -4, 4);
    nff_light(f, -3, 1, 5);
    nff_material(f, 1.0, 0.75, 0.33, 0.8, 0.0, 0.0, 0.0, 1.0);
    pt4 floor[4] = {p4(12, 12, -0.5, 0), p4(-12, 12, -0.5, 0), p4(-12, -12, -0.5, 0),
                    p4(12, -12, -0.5, 0)};
    nff_polygon(f, 4, floor);
    nff_material(f, 1.0, 0.9, 0.7, 0.5, 0.5, 37.0, 0.0, 1.0);
    pt4 dirs[9];
    balls_children(dirs);
    balls_grow(f, dirs, size, p4(0, 0, 0, 0.5), p4(0, 0, 1, 1.0 / 3.0));
}

/* ---- gears ------------------------------------------------------------------ */

#define GEAR_TEETH 36
#define GEAR_OUTER 0.995 /* tip radius over the pitch: meshed gears never touch */
#define GEAR_INNER 0.9   /* root radius over the pitch */

/* The 4 outline points of one tooth at gear_angle: two on the tip circle,
 * two on the root circle (tooth_angle negative: the mirrored outline of
 * the bottom face, so that it faces down). */
static void gear_tooth(double gear_angle, double tooth_angle, pt4 c, pt4 tip, pt4 root, pt4 *out)
{
    const double at[4] = {-0.19, 0.19, 0.3, 0.7}; /* fractions of a tooth's angle */
    for (int i = 0; i < 4; i++) {
        mat4 r = mat_rotate(2, gear_angle + at[i] * tooth_angle);
        out[i] = p4_add(xf_vector(i < 2 ? tip : root, &r), c);
    }
}

/* One gear: the top face (a concave polygon of 4 x 36 = 144 vertices), the
 * 144 side quads, the bottom face. */
static void gear(FILE *f, pt4 c, double offset_angle, double outer, double inner, double thick)
{
    pt4 face[4 * GEAR_TEETH], tip = p4(outer, 0, 0, 0), root = p4(inner, 0, 0, 0);
    double tooth = 2.0 * M_PI / GEAR_TEETH;
    for (int t = 0; t < GEAR_TEETH; t++)
        gear_tooth(offset_angle + 2.0 * M_PI * t / GEAR_TEETH, tooth, c, tip, root, &face[t * 4]);
    nff_polygon(f, 4 * GEAR_TEETH, face);
    for (int i = 0; i < 4 * GEAR_TEETH; i++) {
        int j = (i + 1) % (4 * GEAR_TEETH);
        pt4 q[4] = {face[i], face[i], face[j], face[j]};
        q[1].z -= thick;
        q[2].z -= thick;
        nff_polygon(f, 4, q);
    }
    tip.z = root.z = -thick;
    for (int t = 0; t < GEAR_TEETH; t++)
        gear_tooth(offset_angle - 2.0 * M_PI * t / GEAR_TEETH, -tooth, c, tip, root,
                   &face[t * 4]);
    nff_polygon(f, 4 * GEAR_TEETH, face);
}

static double frac(double x) { return x - floor(x); }

/* Gear (ix, iy, iz) transmits when (4 ix + 2 iy + iz) mod 5 is 0. */
static void gen_gears(FILE *f, int size)
{
    nff_sky(f);
    nff_view(f, p4(-1.1, -2.1, 2.6, 0), p4(0, 0, 0, 0), p4(0, 0, 1, 0), 45, 1, 512);
    nff_light(f, 2, 4, 4);
    nff_light(f, -2, 4, 3);
    nff_light(f, 2, -2.5, 2.5);
    nff_light(f, -1, -4, 2);
    nff_light(f, -1.111, -2.121, 2.626); /* just behind the eye */
    nff_material(f, 1.0, 0.85, 0.7, 0.3, 0.6, 37.0, 0.0, 0.0);
    pt4 ground[4] = {p4(2, 2, 0, 0), p4(-2, 2, 0, 0), p4(-2, -2, 0, 0), p4(2, -2, 0, 0)};
    nff_polygon(f, 4, ground);

    double edge = 1.0 - GEAR_INNER;
    double radius = 1.0 / ((double)size - (double)(size - 1) * edge / 2.0);
    pt4 zero = p4(-1.0 + radius, -1.0 + radius, 1.0, 0);
    double step = radius * (2.0 - edge), zstep = -1.0 / (double)size;
    double thick = fmin(0.1, 1.0 / (2.0 * (double)size));
    for (int iz = 0; iz < size; iz++) {
        for (int iy = 0; iy < size; iy++) {
            for (int ix = 0; ix < size; ix++) {
                pt4 c = p4(zero.x + (double)ix * step, zero.y + (double)iy * step,
                           zero.z + (double)iz * zstep, 0);
                /* a colour that varies from gear to gear, brightest channel 1 */
                double r = 0.01 + frac((double)(ix * 3 + iy * 2 + iz + 1) * 5.0 / 7.0);
                double g = 0.01 + frac((double)(iy * 3 + iz * 2 + ix + 1) * 3.0 / 7.0);
                double b = 0.01 + frac((double)(iz * 3 + ix * 2 + iy + 1) * 2.0 / 7.0);
                double m = fmax(fmax(r, g), b);
                if ((ix * 4 + iy * 2 + iz) % 5 == 0)
                    nff_material(f, r / m, g / m, b / m, 0.2, 0.0, 0.0, 0.8, 1.1);
                else
                    nff_material(f, r / m, g / m, b / m, 1.0, 0.0, 0.0, 0.0, 0.0);
                double angle = M_PI * (double)((ix + iy + iz) % 2) / (double)GEAR_TEETH;
                gear(f, c, angle, GEAR_OUTER * radius, GEAR_INNER * radius, thick);
            }
        }
    }
}

/* ---- mount: fractal mountain and glass spheres --------------------------------- */

/* The SPD's pseudo-random numbers for the mountain, bit for bit (they fix
 * the published scene): a seed hashed from the grid position (x, y), then
 * a linear congruential generator of modulus 134456 drawn in pairs until
 * they fall in the unit disc, and the polar Box-Muller transform of the
 * pair: a normal deviate. The hash is the SPD's original one, patterned
 * at low sizes, kept because the published counts were made with it. */
#define MOUNT_LCG_M 134456
#define MOUNT_LCG_A 8121
#define MOUNT_LCG_C 28411
#define MOUNT_NO 21 /* selects the mountain */

static unsigned long mount_hash(unsigned long a, unsigned long b, int size)
{
    return ((a << (23 - size)) + (b << (15 - size)) + (a << (7 - size))) & 0xffff;
}

static double mount_gauss(long seed)
{
    long x1, x2 = seed;
    double v1, v2, r;
    do {
        x1 = (MOUNT_LCG_C + x2 * MOUNT_LCG_A) % MOUNT_LCG_M;
        x2 = (MOUNT_LCG_C + x1 * MOUNT_LCG_A) % MOUNT_LCG_M;
        v1 = (double)x1 * 2.0 / MOUNT_LCG_M - 1.0;
        v2 = (double)x2 * 2.0 / MOUNT_LCG_M - 1.0;
        r = v1 * v1 + v2 * v2;
    } while (r >= 1.0 || r == 0.0);
    return v1 * sqrt(-2.0 * log(r) / r);
}

typedef struct mount {
    FILE *f;
    int size;         /* size factor: 2^size grid cells a side */
    double n;         /* 2^size */
    double roughness; /* displacement per unit of cell side */
} mount_t;

static double mount_rand(const mount_t *mt, int x, int y)
{
    return mount_gauss(MOUNT_NO + (long)mount_hash((unsigned long)x, (unsigned long)y, mt->size));
}

/* The square of side w cells at (x, y) with corner heights ll, lr, ur, ul:
 * two triangles for one cell, else displace the edge midpoints and the
 * centre and recurse into the four quarters. */
static void mount_grow(const mount_t *mt, int w, int x, int y, double ll, double lr, double ur,
                       double ul)
{
    if (w == 1) {
        double x0 = -1.0 + (double)x * 2.0 / mt->n, x1 = -1.0 + (double)(x + 1) * 2.0 / mt->n;
        double y0 = -1.0 + (double)y * 2.0 / mt->n, y1 = -1.0 + (double)(y + 1) * 2.0 / mt->n;
        pt4 q[4] = {p4(x0, y0, ll, 0), p4(x1, y0, lr, 0), p4(x1, y1, ur, 0), p4(x0, y1, ul, 0)};
        pt4 t0[3] = {q[0], q[1], q[2]}, t1[3] = {q[2], q[3], q[0]};
        nff_polygon(mt->f, 3, t0);
        nff_polygon(mt->f, 3, t1);
        return;
    }
    int h = w >> 1;
    double rise = (double)h * 2.0 / mt->n * mt->roughness;
    double lower = (ll + lr) / 2.0 + rise * mount_rand(mt, x + h, y);
    double right = (lr + ur) / 2.0 + rise * mount_rand(mt, x + w, y + h);
    double upper = (ur + ul) / 2.0 + rise * mount_rand(mt, x + h, y + w);
    double left = (ul + ll) / 2.0 + rise * mount_rand(mt, x, y + h);
    double mid = (ll + lr + ur + ul) / 4.0 + 1.4142136 * rise * mount_rand(mt, x + h, y + h);
    mount_grow(mt, h, x, y, ll, lower, mid, left);
    mount_grow(mt, h, x + h, y, lower, lr, right, mid);
    mount_grow(mt, h, x + h, y + h, mid, right, ur, upper);
    mount_grow(mt, h, x, y + h, left, mid, upper, ul);
}

static void gen_mount(FILE *f, int size)
{
    nff_sky(f);
    nff_view(f, p4(-1.6, 1.6, 1.7, 0), p4(0, 0, 0, 0), p4(0, 0, 1, 0), 45, 0.01, 512);
    nff_light(f, -100, -100, 100);

    /* a tetrahedral pyramid of 4 touching glass spheres of radius 0.17 */
    nff_material(f, 1, 1, 1, 0.1, 0.1, 5.0, 0.9, 1.5);
    pt4 c = p4(-0.8, 0.8, 1.0, 0.17);
    pt4 top = p4(0, 0, c.w * sqrt(3.0 / 2.0), c.w);
    nff_sphere(f, p4_add(c, top));
    pt4 axis = p4_norm(p4(1, 1, 0, 0));
    mat4 down = mat_rotate_axis(axis.x, axis.y, axis.z, acos(-1.0 / 3.0));
    pt4 base = xf_vector(top, &down);
    for (int i = 0; i < 3; i++) {
        mat4 turn = mat_rotate(2, (double)i * 2.0 * M_PI / 3.0);
        nff_sphere(f, p4_add(xf_vector(base, &turn), c));
    }

    nff_material(f, 0.5, 0.45, 0.35, 1.0, 0.0, 0.0, 0.0, 0.0);
    mount_t mt = {f, size, (double)(1 << size), 0};
    double ratio = 2.0 / exp(log(2.0) / (2.2 - 1.0)); /* fractal dimension 2.2 */
    mt.roughness = sqrt(ratio * ratio - 1.0);
    mount_grow(&mt, 1 << size, 0, 0, 0.0, 0.0, 0.0, 0.0);
}

/* ---- rings ------------------------------------------------------------------ */

/* The 30 edge midpoints of a dodecahedron that fits, with its tubes of
 * radius tube, in the unit sphere: 6 pentagons (rings) of 5 points. */
static void rings_dodec(double tube, pt4 v[30])
{
    double scale = 1.0 / (1.0 + tube);
    for (int i = 0; i < 5; i++)
        v[i] = p4(scale * cos((double)i * 2.0 * M_PI / 5.0),
                  scale * sin((double)i * 2.0 * M_PI / 5.0), 0.0, 1.0);
    /* the angle between adjacent faces of a dodecahedron */
    mat4 tilt = mat_rotate(0, 2.0 * acos(cos(M_PI / 3.0) / sin(M_PI / 5.0)));
    for (int p = 1; p < 6; p++) {
        mat4 turn = mat_rotate(2, M_PI * (2.0 * (double)(p - 1) + 1.0) / 5.0);
        for (int i = 0; i < 5; i++) {
            pt4 t = xf_point(v[i], &tilt);
            v[5 * p + i] = xf_point(t, &turn);
        }
    }
}

static void gen_rings(FILE *f, int size)
{
    const double tube = 0.07412; /* cylinder and sphere radius */
    double spread = 1.0 / sin(M_PI / 8.0);
    double ydiff = spread, xzdiff = 1.0;
    pt4 from = p4(-1.0, -spread, 0.5, 0);
    nff_sky(f); /* never seen: the wall fills the view */
    nff_view(f, from, p4(from.x, from.y + 1.0, from.z, 0), p4(0, 0, 1, 0), 45, 1, 512);
    nff_light(f, 3, -spread, 3);
    nff_light(f, -4, -spread, 1);
    nff_light(f, 2, -spread, -4);

    nff_material(f, 1, 1, 1, 1.0, 0.0, 0.0, 0.0, 0.0);
    double wy = ydiff * (size + 1);
    double wxz = 1.01 * (wy - from.y) * tan(M_PI / 8.0); /* the 45-degree view + 1% */
    pt4 wall[4] = {p4(wxz + from.x, wy, wxz + from.z, 0), p4(-wxz + from.x, wy, wxz + from.z, 0),
                   p4(-wxz + from.x, wy, -wxz + from.z, 0),
                   p4(wxz + from.x, wy, -wxz + from.z, 0)};
    nff_polygon(f, 4, wall);

    static const double colour[6][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1},
                                        {0, 1, 1}, {1, 0, 1}, {1, 1, 0}};
    pt4 dodec[30];
    rings_dodec(tube, dodec);
    for (int depth = 0; depth < size; depth++) {
        double oy = ydiff * (double)(depth + 1);
        for (int iz = 0; iz <= depth; iz++) {
            double oz = xzdiff * (double)(2 * iz - depth);
            for (int ix = 0; ix <= depth; ix++) {
                pt4 off = p4(xzdiff * (double)(2 * ix - depth), oy, oz, 0);
                for (int e = 0; e < 30; e++) {
                    int prev = e % 5 == 0 ? e + 4 : e - 1;
                    if (e % 5 == 0)
                        nff_material(f, colour[e / 5][0], colour[e / 5][1], colour[e / 5][2],
                                     0.5, 0.2, 37.0, 0.0, 0.0);
                    pt4 b = p4_add(dodec[e], off), a = p4_add(dodec[prev], off);
                    b.w = a.w = tube;
                    nff_cone(f, b, a);
                    nff_sphere(f, b);
                }
            }
        }
    }
}

/* ---- shells ------------------------------------------------------------------ */

static void gen_shells(FILE *f, int size)
{
    nff_sky(f);
    nff_view(f, p4(-6, -60, 35, 0), p4(0, 8, -15, 0), p4(0, 0, 1, 0), 45, 0.5, 512);
    nff_light(f, -100, -100, 100);
    nff_material(f, 1.0, 0.8, 0.4, 0.8, 0.2, 10.0, 0.0, 1.0);
    /* Pickover's shell, r = k e^(a angle), z = beta r, radius r / gamma,
     * with k 1, a 0.15, beta -2, gamma 1, over 3 turns of 6 pi */
    long steps = (long)(180.0 * pow(2.0, (double)size));
    for (long i = -steps * 2 / 3; i <= steps / 3; i++) {
        double angle = 3.0 * 6.0 * M_PI * (double)i / (double)steps;
        double r = exp(0.15 * angle);
        nff_sphere(f, p4(r * sin(angle), r * cos(angle), -2.0 * r, r));
    }
}

/* ---- tree ----------------------------------------------------------------------- */

/* One branch: a cone from (0,0,0) to (0,0,1) under m, base radius 0.15 x
 * scale narrowing to 0.67 of that, a sphere at its tip, then the two
 * child branches under grow[i] m. */
static void tree_grow(FILE *f, const mat4 grow[2], const mat4 *m, double scale, int depth)
{
    pt4 base = xf_point(p4(0, 0, 0, 0), m), apex = xf_point(p4(0, 0, 1, 0), m);
    base.w = scale * 0.15;
    apex.w = base.w * 0.67;
    nff_cone(f, base, apex);
    nff_sphere(f, apex);
    if (depth <= 0)
        return;
    for (int i = 0; i < 2; i++) {
        mat4 next = mat_mul(&grow[i], m);
        tree_grow(f, grow, &next, scale * 0.67, depth - 1);
    }
}

static void gen_tree(FILE *f, int size)
{
    nff_sky(f);
    nff_view(f, p4(4.5, 0.4, 2.0, 0), p4(0, 0, 1.5, 0), p4(0, 0, 1, 0), 45, 1, 512);
    static const double lights[7][3] = {{-5, 5, 50},   {30, -30, 30}, {-40, -30, 20},
                                        {10, 30, 40},  {-30, 40, 10}, {50, 25, 20},
                                        {-10, -60, 30}};
    for (int i = 0; i < 7; i++)
        nff_light(f, lights[i][0], lights[i][1], lights[i][2]);
    nff_material(f, 0.2, 0.7, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0);
    pt4 field[4] = {p4(50, 50, 0, 0), p4(-50, 50, 0, 0), p4(-50, -50, 0, 0), p4(50, -50, 0, 0)};
    nff_polygon(f, 4, field);
    nff_material(f, 0.55, 0.4, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0);

    /* each child: tilted by its branching angle about x, turned by its
     * divergence about z, shrunk by its contraction and moved to the tip */
    static const double branch[2] = {40.0, 25.0}, diverge[2] = {90.0, 140.0 + 90.0},
                        contract[2] = {0.65, 0.70};
    mat4 grow[2];
    for (int i = 0; i < 2; i++) {
        mat4 tilt = mat_rotate(0, branch[i] * M_PI / 180.0);
        mat4 turn = mat_rotate(2, diverge[i] * M_PI / 180.0);
        mat4 rot = mat_mul(&tilt, &turn);
        mat4 st = mat_identity();
        st.m[0][0] = st.m[1][1] = st.m[2][2] = contract[i];
        st.m[3][2] = 1.0;
        grow[i] = mat_mul(&rot, &st);
    }
    mat4 id = mat_identity();
    tree_grow(f, grow, &id, 1.0, size);
}

/* ---- the command ------------------------------------------------------------------ */

typedef struct spd_scene {
    const char *name;
    void (*gen)(FILE *f, int size);
    int size, min, max; /* the SPD's default size factor, and the range accepted */
    const char *what;
} spd_scene_t;

/* Ranges: up to about a million primitives; the mountain's hash shifts by
 * 7 - size bits, so it stops at 7. */
static const spd_scene_t scenes[] = {
    {"balls", gen_balls, 4, 0, 6, "sphereflake: sum of 9^k (k = 0..SIZE) spheres, 3 lights"},
    {"gears", gen_gears, 4, 1, 10, "SIZE^3 gears, 144-vertex concave faces, some glass, 5 lights"},
    {"mount", gen_mount, 6, 1, 7, "fractal mountain, 2 x 4^SIZE triangles, 4 glass spheres"},
    {"rings", gen_rings, 7, 1, 20, "5 SIZE (SIZE+1) (2 SIZE+1) cylinders and spheres, 3 lights"},
    {"shells", gen_shells, 5, 1, 12, "sea shell of 180 x 2^SIZE + 1 overlapping spheres, 1 light"},
    {"tree", gen_tree, 11, 0, 18, "tree of 2^(SIZE+1) - 1 cones and spheres, 7 lights"},
};
#define NSCENES (sizeof scenes / sizeof scenes[0])

static void spd_usage(FILE *f)
{
    fprintf(f, "usage: rayfarm spd NAME [SIZE] [-o FILE]\n"
               "  writes the SPD scene NAME as NFF to stdout, or to FILE; SIZE is the\n"
               "  SPD's size factor (default: the SPD's own)\n\n");
    for (size_t i = 0; i < NSCENES; i++)
        fprintf(f, "  %-7s size %d (%d..%d): %s\n", scenes[i].name, scenes[i].size, scenes[i].min,
                scenes[i].max, scenes[i].what);
}

int cmd_spd(int argc, char **argv)
{
    const char *name = NULL, *size_arg = NULL, *out = NULL;
    opt_t o;
    opt_init(&o, argc, argv);
    while (opt_next(&o)) {
        if (opt_flag(&o, "-h|--help")) {
            spd_usage(stdout);
            return 0;
        } else if (opt_value(&o, "-o|--output")) {
            out = o.val;
        } else if (o.arg[0] == '-' && o.arg[1] != '\0') {
            fprintf(stderr, "rayfarm spd: unknown option '%s'\n", o.arg);
            spd_usage(stderr);
            return 2;
        } else if (!name) {
            name = o.arg;
        } else if (!size_arg) {
            size_arg = o.arg;
        } else {
            fprintf(stderr, "rayfarm spd: unexpected argument '%s'\n", o.arg);
            return 2;
        }
        if (o.failed) {
            fprintf(stderr, "rayfarm spd: %s\n", o.err);
            return 2;
        }
    }
    if (!name) {
        spd_usage(stderr);
        return 2;
    }
    const spd_scene_t *sc = NULL;
    for (size_t i = 0; i < NSCENES; i++)
        if (strcmp(name, scenes[i].name) == 0)
            sc = &scenes[i];
    if (!sc) {
        fprintf(stderr, "rayfarm spd: unknown scene '%s' (balls, gears, mount, rings, shells, "
                        "tree)\n", name);
        return 2;
    }
    int size = sc->size;
    char err[512];
    if (size_arg && opt_parse_int("SIZE", size_arg, sc->min, sc->max, &size, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm spd: %s: %s\n", sc->name, err);
        return 2;
    }

    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    if (!f) {
        fprintf(stderr, "rayfarm spd: out of memory\n");
        return 1;
    }
    sc->gen(f, size);
    int bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        free(text);
        fprintf(stderr, "rayfarm spd: out of memory\n");
        return 1;
    }
    int rc = 0;
    if (out) {
        if (fileio_write_atomic(out, text, len, 0644, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm spd: %s\n", err);
            rc = 1;
        }
    } else if (fwrite(text, 1, len, stdout) != len || fflush(stdout) != 0) {
        fprintf(stderr, "rayfarm spd: write error on stdout\n");
        rc = 1;
    }
    free(text);
    return rc;
}
