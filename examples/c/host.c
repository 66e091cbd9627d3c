/* A small C host of sunsky: fills a capture in its own buffers (a ground plane, half in the
 * shadow of a wall, lit by known La and Ld under the sunsky lighting model), estimates the light
 * through the C ABI, prints it, and checks it and the error codes. With --vulkan SCENE it also
 * uses the device: renders a capture of SCENE and estimates from it, then runs the real-time
 * loop, reads its newest estimate, moves the inserted object and reads the composite.
 *
 *   cc examples/c/host.c -Iinclude -Ltarget/release -lsunsky -lm -o host
 *   LD_LIBRARY_PATH=target/release ./host --vulkan scenes/wall_holes.toml
 */
#include "sunsky.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define W 64
#define H 48

static int failures = 0;

static void expect(int ok, const char *what) {
    if (!ok) {
        fprintf(stderr, "host: FAILED: %s (last error: %s)\n", what, sunsky_last_error());
        failures++;
    }
}

static SunskyImage image(const float *data, uint32_t format) {
    SunskyImage im = {data, W, H, (uintptr_t)W * format * sizeof(float), format};
    return im;
}

int main(int argc, char **argv) {
    /* The library loaded is the one this host was built against. */
    expect(sunsky_abi_version() == SUNSKY_ABI_VERSION, "the library's ABI version is the header's");
    const float la[3] = {0.3f, 0.35f, 0.4f}, ld[3] = {1.0f, 0.85f, 0.8f};
    const float pi = 3.14159265f;
    /* RGBA albedo and normals (the fourth float ignored), RGB radiance, one float s and c. */
    float *albedo = malloc(sizeof(float) * W * H * 4), *normal = malloc(sizeof(float) * W * H * 4);
    float *radiance = malloc(sizeof(float) * W * H * 3);
    float *shadow = malloc(sizeof(float) * W * H), *sky = malloc(sizeof(float) * W * H);
    float sun[3] = {0.0f, 0.8f, 0.6f}; /* n.l = 0.8 on the ground */
    for (int y = 0; y < H; y++) {
        for (int x = 0; x < W; x++) {
            int i = y * W + x;
            float rho[3] = {0.2f + 0.5f * x / W, 0.5f, 0.7f - 0.4f * y / H};
            float s = x < W / 2 ? 0.0f : 1.0f;            /* the wall's shadow on the left half */
            float c = x < W / 2 ? 0.6f + 0.3f * y / H : 1.0f; /* the wall hides sky near it */
            for (int k = 0; k < 3; k++) {
                albedo[4 * i + k] = rho[k];
                radiance[3 * i + k] = rho[k] / pi * (la[k] * c + ld[k] * s * 0.8f);
            }
            albedo[4 * i + 3] = 1.0f;
            normal[4 * i + 0] = 0.0f, normal[4 * i + 1] = 1.0f, normal[4 * i + 2] = 0.0f, normal[4 * i + 3] = 0.0f;
            shadow[i] = s;
            sky[i] = c;
        }
    }
    SunskyEstimateInput in;
    memset(&in, 0, sizeof in);
    in.albedo = image(albedo, SUNSKY_FORMAT_RGBA32F);
    in.normal = image(normal, SUNSKY_FORMAT_RGBA32F);
    in.sun_shadow = image(shadow, SUNSKY_FORMAT_R32F);
    in.sky_visibility = image(sky, SUNSKY_FORMAT_R32F);
    in.radiance = image(radiance, SUNSKY_FORMAT_RGB32F);
    memcpy(in.sun_direction, sun, sizeof sun);
    in.up[1] = 1.0f;
    in.robust = 1;

    SunskyEstimate est;
    int rc = sunsky_estimate(&in, &est);
    expect(rc == SUNSKY_OK, "sunsky_estimate returns SUNSKY_OK");
    printf("La  %.4f %.4f %.4f  (+- %.1e)\n", est.la[0], est.la[1], est.la[2], est.la_stderr[0]);
    printf("Ld  %.4f %.4f %.4f  (+- %.1e)\n", est.ld[0], est.ld[1], est.ld[2], est.ld_stderr[0]);
    printf("status %d, %u pixels; main light (%.2f %.2f %.2f) x (%.3f %.3f %.3f); SH[0] %.4f\n", est.status,
           est.pixels, est.light.direction[0], est.light.direction[1], est.light.direction[2], est.light.intensity[0],
           est.light.intensity[1], est.light.intensity[2], est.light.sh[0]);
    for (int k = 0; k < 3; k++) {
        expect(fabsf(est.la[k] - la[k]) < 1e-3f * la[k], "La recovered");
        expect(fabsf(est.ld[k] - ld[k]) < 1e-3f * ld[k], "Ld recovered");
    }
    expect(est.status == SUNSKY_ESTIMATE_OK, "status ok");

    /* Errors are codes with a message, never a crash. */
    expect(sunsky_estimate(NULL, &est) == SUNSKY_ERROR_NULL_POINTER, "null input");
    expect(sunsky_estimate(&in, NULL) == SUNSKY_ERROR_NULL_POINTER, "null output");
    expect(strlen(sunsky_last_error()) > 0, "a message after an error");
    SunskyEstimateInput bad = in;
    bad.radiance.stride_bytes = 4; /* shorter than a row */
    expect(sunsky_estimate(&bad, &est) == SUNSKY_ERROR_INVALID_ARGUMENT, "short stride");
    printf("short stride: %s\n", sunsky_last_error());
    bad = in;
    bad.sun_shadow.format = SUNSKY_FORMAT_RGB32F;
    expect(sunsky_estimate(&bad, &est) == SUNSKY_ERROR_INVALID_ARGUMENT, "wrong format");
    expect(sunsky_context_destroy(NULL) == SUNSKY_OK, "destroying null is a no-op");

    if (argc > 2 && strcmp(argv[1], "--vulkan") == 0) {
        SunskyContext *ctx = NULL;
        SunskyScene *scene = NULL;
        SunskyCapture *capture = NULL;
        SunskyLoop *loop = NULL;
        SunskyRenderSettings rs = sunsky_render_settings_default();
        rs.width = 96, rs.height = 72, rs.lights = 32;
        expect(sunsky_context_create(NULL, &ctx) == SUNSKY_OK, "context created");
        char name[256] = "";
        expect(sunsky_context_device_name(ctx, name, sizeof name) == SUNSKY_OK, "device name");
        printf("device: %s\n", name);
        expect(sunsky_scene_load(argv[2], &scene) == SUNSKY_OK, "scene loaded");
        expect(sunsky_capture_render(ctx, scene, &rs, &capture) == SUNSKY_OK, "capture rendered");
        expect(sunsky_capture_estimate(capture, 1, &est) == SUNSKY_OK, "capture estimated");
        printf("capture: La %.3f %.3f %.3f  Ld %.3f %.3f %.3f  status %d\n", est.la[0], est.la[1], est.la[2],
               est.ld[0], est.ld[1], est.ld[2], est.status);
        expect(sunsky_loop_create(ctx, scene, &rs, 48, &loop) == SUNSKY_OK, "loop created");
        uint64_t changed = 0;
        expect(sunsky_loop_run(loop, 12) == SUNSKY_OK, "12 frames");
        expect(sunsky_loop_latest(loop, &est, &changed) == SUNSKY_OK, "newest estimate");
        printf("loop: La %.3f %.3f %.3f  Ld %.3f %.3f %.3f  changed %llu times\n", est.la[0], est.la[1], est.la[2],
               est.ld[0], est.ld[1], est.ld[2], (unsigned long long)changed);
        const float at[3] = {0.3f, 0.3f, 0.2f};
        expect(sunsky_loop_set_object_position(loop, at) == SUNSKY_OK, "object moved");
        uint32_t w = 0, h = 0;
        size_t n = (size_t)rs.width * rs.height * 4;
        float *rgba = malloc(n * sizeof(float));
        expect(sunsky_loop_read_composite(loop, rgba, n, &w, &h) == SUNSKY_OK, "composite read");
        double mean = 0.0;
        for (size_t i = 0; i < n; i += 4) mean += rgba[i + 1];
        printf("composite %ux%u, mean green %.4f\n", w, h, mean / (n / 4));
        expect(mean > 0.0, "composite not black");
        free(rgba);
        uint64_t errors = 1;
        expect(sunsky_context_validation_errors(ctx, &errors) == SUNSKY_OK && errors == 0, "no validation errors");
        expect(sunsky_loop_destroy(loop) == SUNSKY_OK, "loop destroyed");
        expect(sunsky_capture_destroy(capture) == SUNSKY_OK, "capture destroyed");
        expect(sunsky_scene_destroy(scene) == SUNSKY_OK, "scene destroyed");
        expect(sunsky_context_destroy(ctx) == SUNSKY_OK, "context destroyed");
        expect(sunsky_context_destroy(ctx) == SUNSKY_ERROR_INVALID_HANDLE, "destroyed twice: invalid handle");
    }
    free(albedo), free(normal), free(radiance), free(shadow), free(sky);
    if (failures) {
        fprintf(stderr, "host: %d check(s) failed\n", failures);
        return 1;
    }
    printf("host: all checks passed\n");
    return 0;
}
