/*
 * test_malformed.c - hostile and broken input through the real command
 * line: every row writes its files into a fresh temporary directory, runs
 * `$RAYFARM_BIN/rayfarm render DIR/SCENE -o DIR/out.png -q [ARGS]` as a
 * process, and asserts
 *   - the exit status (1: the input was refused, 2: a usage error),
 *   - the message on stderr, which names the file and the place
 *     ("x.json: objects[0].radius", "x.nff:7:", "m.obj:3:", "--depth"),
 *   - that nothing was written: no out.png, no temporary file, the
 *     directory holds exactly the files the row wrote.
 * Rows cover JSON scenes, NFF scenes, OBJ meshes and PNG textures named
 * by a JSON scene, and bad command line values.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "support/files.h"
#include "support/png.h"
#include "support/proc.h"

/* ---- rows ------------------------------------------------------------------ */

/* Generated PNG contents (see make_png). */
enum { TEXT = 0, PNG_BAD_CRC, PNG_TRUNCATED, PNG_HUGE };

typedef struct file_spec {
    const char *name; /* NULL ends the list */
    const char *text; /* contents (kind TEXT) */
    size_t len;       /* bytes of text; 0 = strlen */
    int kind;
} file_spec_t;

typedef struct row {
    file_spec_t files[3];
    const char *scene;   /* file given to render; NULL = files[0].name */
    const char *args[6]; /* extra arguments */
    int no_out;          /* do not pass -o OUT (args say what instead) */
    int status;          /* expected exit status */
    const char *expect;  /* substring of stderr */
} row_t;

#define CAM                                                                                  \
    "\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 40, " \
    "\"width\": 8, \"height\": 6}"
#define JSON(body) {{"x.json", "{" CAM body "}", 0, TEXT}}
#define MESH_SCENE "{" CAM ", \"objects\": [{\"type\": \"mesh\", \"file\": \"m.obj\"}]}"
#define MESH(obj) {{"x.json", MESH_SCENE, 0, TEXT}, {"m.obj", obj, 0, TEXT}}
#define TEX_SCENE                                                                          \
    "{" CAM ", \"materials\": {\"tex\": {\"texture\": {\"type\": \"image\", \"file\": "      \
    "\"t.png\"}}}, \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, " \
    "\"material\": \"tex\"}]}"
#define NFF_V "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 45\nresolution 8 8\n"
#define NFF(text) {{"x.nff", text, 0, TEXT}}
#define OK_SCENE {{"ok.json", "{" CAM "}", 0, TEXT}}

static const char nff_nul[] = NFF_V "s 0 0 0 1\0\n";

static const row_t rows[] = {
    /* JSON scenes */
    {{{"x.json", "{\"camera\": {", 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json:1:12: JSON syntax error"},
    {{{"x.json", "", 0, TEXT}}, NULL, {NULL}, 0, 1, "x.json: empty file"},
    {{{"x.json", "[1, 2]", 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json: expected a JSON object at the top level"},
    {{{"x.json", "{}", 0, TEXT}}, NULL, {NULL}, 0, 1, "x.json: missing key \"camera\""},
    {JSON(", \"cameras\": 1"), NULL, {NULL}, 0, 1, "x.json: unknown key \"cameras\""},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": -1}]"), NULL,
     {NULL}, 0, 1, "x.json: objects[0].radius: expected a number > 0"},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": \"big\"}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0].radius: expected a number > 0"},
    {{{"x.json",
       "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": "
       "180, \"width\": 8, \"height\": 6}}",
       0, TEXT}},
     NULL, {NULL}, 0, 1, "x.json: camera.fov: expected a number in (0, 180)"},
    {{{"x.json",
       "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": "
       "40, \"width\": 0, \"height\": 6}}",
       0, TEXT}},
     NULL, {NULL}, 0, 1, "x.json: camera.width: expected an integer in [1, 32768]"},
    {JSON(", \"objects\": [{\"type\": \"blob\"}]"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].type: unknown type \"blob\""},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, "
          "\"radius\": 2}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0]: duplicate key \"radius\""},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, "
          "\"material\": \"gold\"}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0].material: unknown material \"gold\""},
    {JSON(", \"lights\": [{\"position\": [0, 0, 0], \"color\": [-1, 0, 0]}]"), NULL, {NULL}, 0, 1,
     "x.json: lights[0].color[0]: expected a number >= 0"},
    {JSON(", \"objects\": [{\"type\": \"triangle\", \"vertices\": [[0, 0, 0], [1, 0, 0]]}]"), NULL,
     {NULL}, 0, 1, "x.json: objects[0].vertices: expected an array of 3 points"},
    {JSON(", \"objects\": [{\"type\": \"cone\", \"base\": [0, 0, 0], \"base_radius\": 0, "
          "\"apex\": [0, 1, 0], \"apex_radius\": 0}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0]: base_radius and apex_radius must not both be 0"},
    {JSON(", \"objects\": [{\"type\": \"teapot\", \"tessellation\": 1000}]"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].tessellation: expected an integer in [1, 256]"},
    {JSON(", \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 0, 0]}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0].normal: expected a non-zero vector"},
    {JSON("} {"), NULL, {NULL}, 0, 1, "x.json:1:107: unexpected data after the JSON value"},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 1e999, 0], \"radius\": 1}]"), NULL,
     {NULL}, 0, 1, "x.json: objects[0].center[1]: expected a finite number"},
    {JSON(", \"render\": {\"depth\": 100}"), NULL, {NULL}, 0, 1,
     "x.json: render.depth: expected an integer in [1, 64]"},
    {JSON(", \"materials\": {\"m\": {\"transmit\": 0.5, \"ior\": 0.5}}"), NULL, {NULL}, 0, 1,
     "x.json: materials.m.ior: expected a number >= 1"},
    {JSON(", \"materials\": {\"m\": {\"texture\": {\"type\": \"marble\"}}}"), NULL, {NULL}, 0, 1,
     "x.json: materials.m.texture.type: unknown texture type \"marble\""},
    {JSON(", \"objects\": [{\"type\": \"teapot\", \"transform\": {\"scale\": 0}}]"), NULL, {NULL},
     0, 1, "x.json: objects[0].transform.scale: scale factors must not be 0"},
    {JSON(", \"objects\": [{\"type\": \"cylinder\", \"base\": [0, 0, 0], \"apex\": [0, 0, 0], "
          "\"radius\": 1}]"),
     NULL, {NULL}, 0, 1, "x.json: objects[0].apex: must differ from base"},
    {JSON(", \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0], \"radius\": 1}]"), NULL,
     {NULL}, 0, 1, "x.json: objects[0].center: expected an array of 3 numbers"},

    /* OBJ meshes named by a JSON scene */
    {MESH("v 0 0 0\nv 1 0 0\nf 1 2 5\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:3: vertex index 5 out of range"},
    {MESH("v 0 0\n"), NULL, {NULL}, 0, 1, "x.json: objects[0].file: m.obj:1: 'v' needs 3 numbers"},
    {MESH("v 0 0 0\nv 1 0 0\nf 1 2\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:3: face has 2 vertices, needs at least 3"},
    {MESH("v 1 x 2\n"), NULL, {NULL}, 0, 1, "x.json: objects[0].file: m.obj:1: malformed number 'x'"},
    {MESH("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/ 2 3\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:4: malformed face vertex '1/'"},
    {MESH("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:4: vertex index 0"},
    {MESH("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/2 2/1 3/1\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:5: texture index 2 out of range"},
    {MESH("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//3 2//1 3//1\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:4: normal index 3 out of range"},
    {MESH("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -1 -2\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:4: vertex index -4 out of range"},
    {MESH("v 1e999 0 0\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:1: non-finite number '1e999'"},
    {MESH("bogus 1 2 3\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:1: unknown statement 'bogus'"},
    {MESH(""), NULL, {NULL}, 0, 1, "x.json: objects[0].file: m.obj: no faces"},
    /* control bytes from a file never reach the terminal: replaced by '?' */
    {MESH("v 0 0 0\n\033[2Jred 1 2 3\n"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj:2: unknown statement '?[2Jred'"},
    {JSON(", \"objects\": [{\"type\": \"mesh\", \"file\": \"a\\u001b[2Jb.obj\"}]"), NULL,
     {NULL}, 0, 1, "x.json: objects[0].file: a?[2Jb.obj: asset name contains a control character"},
    /* one polygon may not stall a worker (ear clipping is quadratic) */
    {NFF(NFF_V "p 100000\n0 0 0\n"), NULL, {NULL}, 0, 1,
     "x.nff:7: polygon has 100000 vertices, the limit is 8192"},
    {{{"x.json", MESH_SCENE, 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: m.obj: cannot open"},
    {JSON(", \"objects\": [{\"type\": \"mesh\", \"file\": \"../m.obj\"}]"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: ../m.obj: \"..\" is refused"},
    {JSON(", \"objects\": [{\"type\": \"mesh\", \"file\": \"/etc/passwd\"}]"), NULL, {NULL}, 0, 1,
     "x.json: objects[0].file: /etc/passwd: absolute paths are refused"},

    /* PNG textures named by a JSON scene */
    {{{"x.json", TEX_SCENE, 0, TEXT}, {"t.png", "GIF89a not a png", 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: not a PNG file"},
    {{{"x.json", TEX_SCENE, 0, TEXT}, {"t.png", "", 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: not a PNG file"},
    {{{"x.json", TEX_SCENE, 0, TEXT}, {"t.png", NULL, 0, PNG_BAD_CRC}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: invalid PNG: IHDR: CRC error"},
    {{{"x.json", TEX_SCENE, 0, TEXT}, {"t.png", NULL, 0, PNG_TRUNCATED}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: invalid PNG: truncated PNG data"},
    {{{"x.json", TEX_SCENE, 0, TEXT}, {"t.png", NULL, 0, PNG_HUGE}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: image 100000x100000 exceeds the limit"},
    {{{"x.json", TEX_SCENE, 0, TEXT}}, NULL, {NULL}, 0, 1,
     "x.json: materials.tex.texture.file: t.png: cannot open"},

    /* NFF scenes */
    {NFF(NFF_V "s 0 0 0\n"), NULL, {NULL}, 0, 1, "x.nff:7: expected 4 numbers after 's', found 3"},
    {NFF(NFF_V "q 1 2\n"), NULL, {NULL}, 0, 1, "x.nff:7: unknown record 'q'"},
    {NFF("v\nfrom 0 0 5\nat 0 0 0\nangle 45\nresolution 8 8\n"), NULL, {NULL}, 0, 1,
     "x.nff:1: 'v' record without 'up'"},
    {NFF(NFF_V "s 0 0 0 0\n"), NULL, {NULL}, 0, 1, "x.nff:7: sphere radius must be > 0"},
    {NFF(NFF_V "p 2\n0 0 0\n1 0 0\n"), NULL, {NULL}, 0, 1,
     "x.nff:7: polygon needs at least 3 vertices, got 2"},
    {NFF("v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 200\nresolution 8 8\n"), NULL, {NULL}, 0, 1,
     "x.nff:5: angle must be in (0, 180) degrees"},
    {NFF("v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 45\nresolution 0 8\n"), NULL, {NULL}, 0, 1,
     "x.nff:6: resolution must be in [1, 32768]"},
    {NFF(NFF_V "s 0 0 1x 1\n"), NULL, {NULL}, 0, 1, "x.nff:7: expected a number, got '1x'"},
    {{{"x.nff", nff_nul, sizeof nff_nul - 1, TEXT}}, NULL, {NULL}, 0, 1,
     "x.nff:7: NUL byte in the text"},
    {NFF(""), NULL, {NULL}, 0, 1, "x.nff: no records (empty file)"},
    {NFF(NFF_V "f 1 1 1 1 0 0 0.5 0\n"), NULL, {NULL}, 0, 1,
     "x.nff:7: 'f' index of refraction must be > 0 for T > 0"},
    {NFF(NFF_V "c 0 0 0 1 0 0 0 1\n"), NULL, {NULL}, 0, 1,
     "x.nff:7: cone base and apex are the same point"},
    {NFF(NFF_V "p 3\n0 0 0\n1 0 0\n"), NULL, {NULL}, 0, 1,
     "x.nff:7: expected 9 numbers after 'p 3', found 6"},
    {NFF(NFF_V "v\n"), NULL, {NULL}, 0, 1, "x.nff:7: second 'v' record"},
    {NFF(NFF_V "1 2 3\n"), NULL, {NULL}, 0, 1, "x.nff:7: unexpected number '1'"},
    {NFF(NFF_V "s 0 0 inf 1\n"), NULL, {NULL}, 0, 1, "x.nff:7: 'inf' is not a finite number"},

    /* bad command line values (a valid scene) */
    {OK_SCENE, NULL, {"--size", "0x0"}, 0, 2,
     "--size: image size 0x0: at least 1 and at most 65536 per side"},
    {OK_SCENE, NULL, {"--size", "70000x10"}, 0, 2,
     "--size: image size 70000x10: at least 1 and at most 65536 per side"},
    {OK_SCENE, NULL, {"--size", "10"}, 0, 2, "--size: expected WxH"},
    {OK_SCENE, NULL, {"--aa", "grid:0"}, 0, 2,
     "--aa: expected none, whitted, grid:N (N 1..16) or adaptive, got 'grid:0'"},
    {OK_SCENE, NULL, {"--aa", "adaptive:4"}, 0, 2, "or adaptive, got 'adaptive:4'"},
    {OK_SCENE, NULL, {"--aa-tolerance", "1.5"}, 0, 2,
     "--aa-tolerance: aa_tolerance 1.5: must be a number in [0, 1]"},
    {OK_SCENE, NULL, {"--aa-tolerance", "x"}, 0, 2, "--aa-tolerance: expected a number"},
    {OK_SCENE, NULL, {"--depth", "0"}, 0, 2, "--depth: max_depth 0: must be 1..64"},
    {OK_SCENE, NULL, {"--depth", "x"}, 0, 2, "--depth: expected an integer, got 'x'"},
    {OK_SCENE, NULL, {"--threads", "abc"}, 0, 2, "--threads: expected an integer"},
    {OK_SCENE, NULL, {"--accel", "foo"}, 0, 2, "--accel: expected none, sphere, spheres, bvh or embree"},
    {OK_SCENE, NULL, {"--cutoff", "2"}, 0, 2, "--cutoff: cutoff 2: must be a number in [0, 1]"},
    {OK_SCENE, NULL, {"--aa-depth", "9"}, 0, 2, "--aa-depth: aa_depth 9: must be 0..6"},
    {OK_SCENE, NULL, {"--aa-threshold", "nan"}, 0, 2, "--aa-threshold: expected a number"},
    {OK_SCENE, NULL, {"--aa-threshold", "2e30"}, 0, 2,
     "--aa-threshold: aa_threshold 2e+30: must be a number in [0, 1e+30]"},
    {OK_SCENE, NULL, {"--texture-filter", "cubic"}, 0, 2, "--texture-filter: expected bilinear"},
    {OK_SCENE, NULL, {"--band-rows", "-1"}, 0, 2, "--band-rows: expected an integer"},
    {OK_SCENE, NULL, {"--workers", "0"}, 0, 2, "--workers: expected an integer in 1..64"},
    {OK_SCENE, NULL, {"--output-transfer", "gamma"}, 0, 2, "--output-transfer: expected srgb or linear"},
    {OK_SCENE, NULL, {"--exr-pixel", "int"}, 0, 2, "--exr-pixel: expected half or float"},
    {OK_SCENE, NULL, {"-o", "/tmp/rf-malformed-never.exr", "--16bit"}, 1, 2,
     "rf-malformed-never.exr: bits 16: an OpenEXR frame has no PNG bits"},
    {OK_SCENE, NULL, {"-o", "/tmp/rf-malformed-never.exr", "--output-transfer", "srgb"}, 1, 2,
     "rf-malformed-never.exr: transfer srgb: an OpenEXR frame holds linear values"},
    /* refused before a local farm starts */
    {OK_SCENE, NULL, {"-o", "/tmp/rf-malformed-never.exr", "--workers", "2", "--16bit"}, 1, 2,
     "bits 16: an OpenEXR frame has no PNG bits"},
    {OK_SCENE, NULL, {"--bogus"}, 0, 2, "unexpected argument '--bogus'"},
    {OK_SCENE, NULL, {"-o"}, 1, 2, "-o needs a value"},
    {{{"scene.txt", "x", 0, TEXT}}, NULL, {NULL}, 0, 1, "scene.txt: unknown scene format"},
    {OK_SCENE, "nothere.json", {NULL}, 0, 1, "nothere.json: cannot open"},
};
#define NROWS (sizeof rows / sizeof rows[0])

/* ---- PNG bytes ------------------------------------------------------------- */

/* Signature + IHDR (w x h RGB8) [+ an IDAT]; bad_crc flips the IHDR CRC. */
static png_buf_t make_png(uint32_t w, uint32_t h, int bad_crc, int idat)
{
    png_buf_t b = {0};
    png_start(&b, w, h, 8, 2, 0);
    if (bad_crc)
        b.p[b.n - 1] ^= 1;
    if (idat) {
        static const uint8_t z[] = {0x78, 0x9c, 0x63, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01};
        png_chunk(&b, "IDAT", z, sizeof z);
    }
    return b;
}

/* ---- running one row --------------------------------------------------------- */

static void run_row(const char *bin, const char *top, size_t i)
{
    const row_t *r = &rows[i];
    char dir[512], path[1024], out[1024], errpath[1024];
    snprintf(dir, sizeof dir, "%s/row%02zu", top, i);
    assert_int_equal(mkdir(dir, 0700), 0);
    int nfiles = 0;
    for (int k = 0; k < 3 && r->files[k].name; k++) {
        const file_spec_t *f = &r->files[k];
        snprintf(path, sizeof path, "%s/%s", dir, f->name);
        if (f->kind == TEXT) {
            write_file(path, f->text, f->len ? f->len : strlen(f->text));
        } else {
            png_buf_t png = f->kind == PNG_BAD_CRC     ? make_png(2, 2, 1, 1)
                            : f->kind == PNG_TRUNCATED ? make_png(2, 2, 0, 0)
                                                       : make_png(100000, 100000, 0, 1);
            write_file(path, png.p, png.n);
            free(png.p);
        }
        nfiles++;
    }
    snprintf(path, sizeof path, "%s/%s", dir, r->scene ? r->scene : r->files[0].name);
    snprintf(out, sizeof out, "%s/out.png", dir);
    snprintf(errpath, sizeof errpath, "%s/row%02zu.err", top, i);

    const char *argv[12];
    int n = 0;
    argv[n++] = bin;
    argv[n++] = "render";
    argv[n++] = path;
    if (!r->no_out) {
        argv[n++] = "-o";
        argv[n++] = out;
    }
    argv[n++] = "-q";
    for (int k = 0; k < 6 && r->args[k]; k++)
        argv[n++] = r->args[k];
    argv[n] = NULL;

    int st = proc_reap(proc_spawn(argv, "/dev/null", errpath, 0), -1);
    char *err = slurp_or_fail(errpath, NULL);
    if (st != r->status || !strstr(err, r->expect))
        fail_msg("row %zu (%s %s): status %d%s, expected %d and \"%s\"; stderr:\n%s", i,
                 r->files[0].name, r->args[0] ? r->args[0] : "", st,
                 st > 128 ? " (killed by a signal)" : "", r->status, r->expect, err);
    free(err);
    /* nothing written: no output, no temporary file */
    struct stat sb;
    assert_int_not_equal(stat(out, &sb), 0);
    assert_int_equal(count_entries(dir), nfiles);
    remove_tree(dir);
    unlink(errpath);
}

static void test_malformed_rows(void **state)
{
    (void)state;
    const char *bin = test_bin("rayfarm");
    if (access(bin, X_OK) != 0)
        fail_msg("%s not found (set RAYFARM_BIN)", bin);
    char top[] = "/tmp/rf-malformed-XXXXXX";
    assert_non_null(mkdtemp(top));
    for (size_t i = 0; i < NROWS; i++)
        run_row(bin, top, i);
    assert_int_equal(count_entries(top), 0);
    assert_int_equal(rmdir(top), 0);
    print_message("%zu malformed inputs refused\n", NROWS);
}

/* The table covers every format, and enough of them. */
static void test_table_coverage(void **state)
{
    (void)state;
    int json = 0, nff = 0, obj = 0, png = 0, cli = 0;
    for (size_t i = 0; i < NROWS; i++) {
        const row_t *r = &rows[i];
        if (r->status == 2)
            cli++;
        else if (strstr(r->expect, ".obj"))
            obj++;
        else if (strstr(r->expect, ".png"))
            png++;
        else if (strstr(r->expect, ".nff"))
            nff++;
        else if (strstr(r->expect, ".json"))
            json++;
    }
    assert_true(NROWS >= 30);
    assert_true(json >= 5 && nff >= 5 && obj >= 5 && png >= 5 && cli >= 5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_table_coverage),
        cmocka_unit_test(test_malformed_rows),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
