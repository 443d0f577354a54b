/*
 * fuzz.h - the entry points shared by the libFuzzer targets (tests/fuzz/
 * fuzz_*.c, built by `make fuzz`) and the regression test that replays
 * every corpus and crash file through them (tests/test_fuzz_regress.c).
 *
 * Each entry feeds one input through one decoder the way rayfarm does on
 * hostile bytes (a scene file, a mesh, a texture, a network message, a
 * bundle) and, when the input is accepted, goes on as far as the program
 * would: commit the scene and render a few pixels, re-encode the message.
 * An entry returns
 *   FUZZ_ACCEPTED   the input was valid and everything after it worked;
 *   FUZZ_REFUSED    the input was refused with a clean message in err that
 *                   names the input ("fuzz.nff:3: ...");
 *   FUZZ_BROKEN     a property failed that is not a crash but a bug: a
 *                   refusal without a message or without the file name, a
 *                   message that does not survive a re-encode, a valid
 *                   bundle that does not pack back to the same bytes; err
 *                   says which. The fuzz targets abort on it so libFuzzer
 *                   keeps the input.
 * Crashes, leaks and undefined behaviour are caught by the sanitizers.
 *
 * The test build includes the .c files directly (the Makefile links
 * tests/test_*.c with librayfarm.a only); FUZZ_NO_MAIN leaves out each
 * target's LLVMFuzzerTestOneInput.
 */
#ifndef RF_FUZZ_H
#define RF_FUZZ_H

#include <stddef.h>
#include <stdint.h>

#include "load/scene_load.h"
#include "scene/scene.h"

enum { FUZZ_ACCEPTED = 0, FUZZ_REFUSED = 1, FUZZ_BROKEN = 2 };

/* Names the inputs get in messages (each message must start with one). */
#define FUZZ_JSON_NAME "fuzz.json"
#define FUZZ_NFF_NAME "fuzz.nff"
#define FUZZ_OBJ_NAME "fuzz.obj"
#define FUZZ_PNG_NAME "fuzz.png"

/* A JSON scene; the bundle it reads assets from holds "m.obj" (a cube),
 * "t.png" (a 2x2 RGB texture) and "bad.png" (not a PNG). */
int fuzz_json_input(const uint8_t *data, size_t len, char *err, size_t errlen);
/* An NFF scene. */
int fuzz_nff_input(const uint8_t *data, size_t len, char *err, size_t errlen);
/* An OBJ mesh added to an empty scene. */
int fuzz_obj_input(const uint8_t *data, size_t len, char *err, size_t errlen);
/* A PNG texture (texture_new_png), sampled with both filters. */
int fuzz_png_input(const uint8_t *data, size_t len, char *err, size_t errlen);
/* A wire message. Layout of the input: one flags byte (bit 0: put the
 * PROTO_HEADER in front as frame 0), then frames, each a u16
 * little-endian length and that many bytes (a short last frame takes what
 * is left), at most PROTO_MAX_FRAMES + 1 frames. */
int fuzz_proto_input(const uint8_t *data, size_t len, char *err, size_t errlen);
/* A scene bundle (bundle_unpack without a hash), then its main scene. */
int fuzz_bundle_input(const uint8_t *data, size_t len, char *err, size_t errlen);

/* ---- helpers (tests/fuzz/fuzz_common.c) ---------------------------------- */

/* Load limits small enough for fast executions (5000 primitives, 64K
 * texels, 4096 pixels a side). */
void fuzz_limits(load_limits_t *lim);

/* Commits s (taking ownership: it is destroyed here) with the accel kind
 * picked by `pick`, and renders a 4x3 image with trace depth 4. Returns
 * FUZZ_ACCEPTED, or FUZZ_REFUSED with "NAME: reason" when the commit
 * refuses the scene, FUZZ_BROKEN when it refuses without a reason. */
int fuzz_commit_render(scene_t *s, const char *name, unsigned pick, char *err, size_t errlen);

/* Checks the message of a refusal: non-empty and starting with prefix
 * (NULL: any); with FUZZ_CLEAN_MESSAGES set in the environment also free
 * of control characters (messages reach terminals and logs). Returns
 * FUZZ_REFUSED, or FUZZ_BROKEN with err rewritten to say what is wrong. */
int fuzz_refused(const char *prefix, char *err, size_t errlen);

/* A small hash of the input, used to vary settings with it. */
unsigned fuzz_pick(const uint8_t *data, size_t len);

#endif
