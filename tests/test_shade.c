/*
 * test_shade.c - optics: refraction, total internal reflection, Fresnel.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "render/shade.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Naive code computes sqrt(1 - eta^2 (1 - cos^2)) without checking the
 * sign and returns NaN directions past the critical angle. */
static void test_tir_past_critical_angle(void **state)
{
    (void)state;
    double eta = 1.5; /* glass to air */
    double crit = asin(1.0 / eta);
    vec3 n = v3(0, 0, 1);
    for (int i = 1; i < 1000; i++) {
        double th = crit + (M_PI / 2 - crit) * i / 1000.0;
        vec3 d = v3(sin(th), 0, -cos(th));
        vec3 t;
        assert_false(shade_refract(d, n, eta, &t));
        assert_true(shade_fresnel(cos(th), eta) == 1.0); /* reflectance exactly 1 */
    }
}

/* Below the critical angle, and from outside at every angle (even
 * grazing), refraction happens and gives a finite unit vector obeying
 * Snell's law. */
static void test_refract_snell_and_grazing(void **state)
{
    (void)state;
    vec3 n = v3(0, 0, 1);
    for (int i = 0; i <= 1000; i++) {
        double th = (M_PI / 2) * i / 1000.0; /* up to exactly grazing */
        vec3 d = v3(sin(th), 0, -cos(th));
        vec3 t;
        assert_true(shade_refract(d, n, 1.0 / 1.5, &t)); /* air to glass: never TIR */
        assert_true(v3_finite(t));
        assert_true(fabs(v3_len(t) - 1.0) < 1e-12);
        double sin_t = sqrt(t.x * t.x + t.y * t.y);
        assert_true(fabs(sin_t * 1.5 - sin(th)) < 1e-9);
        assert_true(t.z < 0 || i == 1000);
    }
}

/* Transmittance from the Fresnel transmission amplitudes, computed apart
 * from shade_fresnel(): T = (eta_t cos_t / eta_i cos_i) (t_s^2 + t_p^2) / 2
 * with t_s = 2 eta_i cos_i / (eta_i cos_i + eta_t cos_t) and
 * t_p = 2 eta_i cos_i / (eta_t cos_i + eta_i cos_t); 0 past the critical
 * angle. */
static double fresnel_transmittance(double cos_i, double eta_i, double eta_t)
{
    double sin2_t = (eta_i / eta_t) * (eta_i / eta_t) * (1 - cos_i * cos_i);
    if (sin2_t >= 1 || cos_i <= 0)
        return 0;
    double cos_t = sqrt(1 - sin2_t);
    double ts = 2 * eta_i * cos_i / (eta_i * cos_i + eta_t * cos_t);
    double tp = 2 * eta_i * cos_i / (eta_t * cos_i + eta_i * cos_t);
    return (eta_t * cos_t) / (eta_i * cos_i) * 0.5 * (ts * ts + tp * tp);
}

/* Reflectance plus transmittance is 1 at every angle, from both sides:
 * shade_fresnel()'s R against T computed from the transmission amplitudes
 * (a sign or index slip in either formula breaks the sum). Naive code
 * using Schlick's approximation misses by up to 0.17 on these pairs. Normal
 * incidence gives ((n1 - n2) / (n1 + n2))^2. */
static void test_fresnel_energy(void **state)
{
    (void)state;
    const double iors[][2] = {{1, 1.5}, {1.5, 1}, {1, 1.33}, {1.33, 1}, {1.33, 1.5}, {1, 1}};
    for (size_t k = 0; k < sizeof iors / sizeof iors[0]; k++) {
        double ei = iors[k][0], et = iors[k][1];
        for (int i = 1; i <= 2000; i++) {
            double c = i / 2000.0;
            double r = shade_fresnel(c, ei / et);
            double t = fresnel_transmittance(c, ei, et);
            assert_true(isfinite(r));
            assert_true(r >= 0 && r <= 1);
            assert_true(fabs(r + t - 1.0) < 1e-12);
        }
    }
    double r0 = shade_fresnel(1.0, 1.0 / 1.5);
    assert_true(fabs(r0 - 0.04) < 1e-12);
    assert_true(shade_fresnel(1.0, 1.0) == 0.0);
    /* grazing from outside: total reflection in the limit */
    assert_true(fabs(shade_fresnel(0.0, 1.0 / 1.5) - 1.0) < 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tir_past_critical_angle),
        cmocka_unit_test(test_refract_snell_and_grazing),
        cmocka_unit_test(test_fresnel_energy),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
