/*
 * cmd_export.c - `rayfarm export SCENE -o OUT.pov`: the loaded scene as
 * POV-Ray 3.7 scene language, so that `make bench` can time POV-Ray on
 * exactly the geometry rayfarm traces (same camera, lights, spheres,
 * cones, planes and triangles, smooth triangles where rayfarm shades
 * smoothly; triangles are grouped into one POV mesh per material, which
 * POV bounds with its own hierarchy). Finishes map one to one (ambient,
 * diffuse, phong, reflection, filter + ior); textures are approximated:
 * a checker on a plane becomes a POV checker of the same period, image
 * textures their material colour. Speed, not pixels, is compared.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "render_opts.h"
#include "scene/scene.h"
#include "scene/texture.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void pv(FILE *f, vec3 v) { fprintf(f, "<%.9g, %.9g, %.9g>", v.x, v.y, v.z); }

static void write_material(FILE *f, const scene_t *s, uint32_t i)
{
    const material_t *m = &s->materials[i];
    const texture_t *t = m->texture >= 0 ? s->textures[m->texture] : NULL;
    fprintf(f, "#declare M%u = material { texture { ", i);
    if (t && t->kind == TEX_CHECKER) {
        vec3 a = v3_mul(m->color, t->c0), b = v3_mul(m->color, t->c1);
        fprintf(f, "pigment { checker color rgb ");
        pv(f, a);
        fprintf(f, " color rgb ");
        pv(f, b);
        fprintf(f, " scale %.9g } ", 1.0 / t->su);
    } else {
        fprintf(f, "pigment { color rgbf <%.9g, %.9g, %.9g, %.9g> } ", m->color.x, m->color.y,
                m->color.z, m->kt);
    }
    fprintf(f, "finish { ambient %.9g diffuse %.9g", m->ka, m->kd);
    if (m->ks > 0)
        fprintf(f, " phong %.9g phong_size %.9g", m->ks, m->shininess);
    if (m->kr > 0)
        fprintf(f, " reflection %.9g", m->kr);
    fprintf(f, " } }");
    if (m->kt > 0)
        fprintf(f, " interior { ior %.9g }", m->ior);
    fprintf(f, " }\n");
}

static int export_pov(const scene_t *s, const render_settings_t *rs, FILE *f)
{
    const camera_t *c = &s->camera;
    double aspect = (double)rs->width / rs->height;
    double hfov = 2.0 * atan(tan(c->fov * M_PI / 360.0) * aspect) * 180.0 / M_PI;
    fprintf(f, "// exported by rayfarm export: %u spheres, %u triangles, %u cones, %u planes\n",
            s->nspheres, s->ntris, s->ncones, s->nplanes);
    fprintf(f, "#version 3.7;\nglobal_settings { assumed_gamma 1.0 max_trace_level %d "
               "ambient_light ",
            rs->max_depth);
    pv(f, s->ambient);
    fprintf(f, " }\nbackground { color rgb ");
    pv(f, s->background);
    fprintf(f, " }\ncamera { perspective location ");
    pv(f, c->eye);
    fprintf(f, " sky ");
    pv(f, c->up);
    fprintf(f, " up <0, 0, 1> right <%.9g, 0, 0> look_at ", -aspect);
    pv(f, c->look_at);
    fprintf(f, " angle %.9g }\n", hfov);
    for (uint32_t i = 0; i < s->nlights; i++) {
        fprintf(f, "light_source { ");
        pv(f, s->lights[i].pos);
        fprintf(f, " color rgb ");
        pv(f, s->lights[i].color);
        fprintf(f, " }\n");
    }
    for (uint32_t i = 0; i < s->nmaterials; i++)
        write_material(f, s, i);
    for (uint32_t i = 0; i < s->nspheres; i++) {
        const sphere_t *sp = &s->spheres[i];
        fprintf(f, "sphere { ");
        pv(f, sp->c);
        fprintf(f, ", %.9g material { M%u } }\n", sp->r, sp->material);
    }
    for (uint32_t i = 0; i < s->ncones; i++) {
        const cone_t *cn = &s->cones[i];
        fprintf(f, "cone { ");
        pv(f, cn->base);
        fprintf(f, ", %.9g, ", cn->rb);
        pv(f, cn->apex);
        fprintf(f, ", %.9g open material { M%u } }\n", cn->ra, cn->material);
    }
    for (uint32_t i = 0; i < s->nplanes; i++) {
        const plane_t *p = &s->planes[i];
        fprintf(f, "plane { ");
        pv(f, p->n);
        fprintf(f, ", %.9g material { M%u } }\n", p->d, p->material);
    }
    for (uint32_t m = 0; m < s->nmaterials; m++) {
        int open = 0;
        for (uint32_t i = 0; i < s->ntris; i++) {
            const tri_t *t = &s->tris[i];
            if ((t->material & TRI_MAT_MASK) != m)
                continue;
            vec3 a = s->pos[t->v[0]], b = s->pos[t->v[1]], cc = s->pos[t->v[2]];
            if (v3_len(v3_cross(v3_sub(b, a), v3_sub(cc, a))) == 0)
                continue; /* POV warns about degenerate triangles */
            if (!open) {
                fprintf(f, "mesh {\n");
                open = 1;
            }
            if (t->material & TRI_SMOOTH) {
                fprintf(f, " smooth_triangle { ");
                for (int k = 0; k < 3; k++) {
                    pv(f, s->pos[t->v[k]]);
                    fputc(',', f);
                    pv(f, v3_norm(s->nrm[t->v[k]]));
                    fputs(k < 2 ? ", " : " }\n", f);
                }
            } else {
                fprintf(f, " triangle { ");
                pv(f, a);
                fputc(',', f);
                pv(f, b);
                fputc(',', f);
                pv(f, cc);
                fprintf(f, " }\n");
            }
        }
        if (open)
            fprintf(f, " material { M%u }\n}\n", m);
    }
    return ferror(f) ? -1 : 0;
}

int cmd_export(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    for (int i = 1; i < argc; i++) {
        int r = render_opts_parse_one(&o, argc, argv, &i);
        if (r < 0)
            return 2;
        if (r == 0) {
            if (argv[i][0] == '-' || o.scene) {
                fprintf(stderr, "usage: rayfarm export SCENE -o OUT.pov [--size WxH] [--depth N]\n");
                return 2;
            }
            o.scene = argv[i];
        }
    }
    if (!o.scene || !o.out) {
        fprintf(stderr, "usage: rayfarm export SCENE -o OUT.pov [--size WxH] [--depth N]\n");
        return 2;
    }
    char err[1024];
    render_times_t t = {0};
    assets_t assets;
    scene_t *s = render_opts_load_scene(o.scene, ACCEL_NONE, NULL, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return 1;
    }
    render_settings_t rs = o.rs;
    int rc = render_settings_resolve(&rs, s, err, sizeof err);
    FILE *f = rc == 0 ? fopen(o.out, "w") : NULL;
    if (rc == 0 && !f)
        snprintf(err, sizeof err, "%s: cannot write", o.out);
    if (f) {
        rc = export_pov(s, &rs, f);
        if (fclose(f) != 0 || rc != 0) {
            snprintf(err, sizeof err, "%s: write failed", o.out);
            rc = -1;
        }
    } else {
        rc = -1;
    }
    if (rc)
        fprintf(stderr, "rayfarm: %s\n", err);
    scene_destroy(&s);
    return rc ? 1 : 0;
}
