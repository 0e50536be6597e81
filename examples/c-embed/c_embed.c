/* c-embed: the smallest useful C program on dd.h. Loads a model, reads one frame of camera
 * images with stb_image, runs the clip without LiDAR (or with per-view depth maps if the
 * model needs them) and writes each view's depth as a raw float32 file.
 *
 *   c-embed MODEL.gguf OUT_PREFIX IMAGE... (one image per camera, ring order)
 *
 * Cameras get a simple default calibration (fx = fy = 0.8 width, centred principal point,
 * a ring of yaw angles); real applications pass their own K and poses. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_ONLY_JPEG
#include <stb/stb_image.h>

#include "dd.h"

int main(int argc, char **argv) {
    dd_model_params mp = dd_model_default_params();
    dd_run_params rp = dd_run_default_params();
    dd_model *model = NULL;
    dd_result *result = NULL;
    dd_view *views;
    unsigned char **pixels;
    float **lidar;
    dd_clip clip = dd_clip_init();
    int n, i, w = 0, h = 0, status = 0, rw, rh, rf, rv;

    if (argc < 4) {
        fprintf(stderr, "usage: c-embed MODEL.gguf OUT_PREFIX IMAGE...\n");
        return 2;
    }
    n = argc - 3;
    if (dd_model_load(argv[1], &mp, &model) != DD_OK) {
        fprintf(stderr, "c-embed: %s\n", dd_last_error());
        return 3;
    }
    views = calloc((size_t)n, sizeof *views);
    pixels = calloc((size_t)n, sizeof *pixels);
    lidar = calloc((size_t)n, sizeof *lidar);
    for (i = 0; i < n; ++i) {
        const float yaw = 6.2831853f * (float)i / (float)n;
        int c, k;
        pixels[i] = stbi_load(argv[3 + i], &w, &h, &c, 3);
        if (!pixels[i]) {
            fprintf(stderr, "c-embed: %s: %s\n", argv[3 + i], stbi_failure_reason());
            status = 2;
            goto done;
        }
        views[i].pixels = pixels[i];
        views[i].width = w;
        views[i].height = h;
        views[i].format = DD_PIXEL_RGB8;
        views[i].K[0] = views[i].K[4] = 0.8f * (float)w;
        views[i].K[2] = (float)w / 2;
        views[i].K[5] = (float)h / 2;
        views[i].K[8] = 1;
        /* camera-to-world: yaw about the (downward) y axis */
        views[i].pose[0] = cosf(yaw); views[i].pose[2] = sinf(yaw);
        views[i].pose[5] = 1;
        views[i].pose[8] = -sinf(yaw); views[i].pose[10] = cosf(yaw);
        views[i].pose[15] = 1;
        views[i].convention = DD_POSE_CAM_TO_WORLD;
        /* A sparse "LiDAR" hint of 10 m on a coarse grid, so LiDAR-only models can run too. */
        lidar[i] = calloc((size_t)w * (size_t)h, sizeof(float));
        for (k = 0; k < w * h; k += 97) lidar[i][k] = 10.0f;
        views[i].sparse_depth = lidar[i];
    }
    clip.frames = 1;
    clip.views = n;
    clip.images = views;
    if (dd_run(model, &clip, &rp, &result) != DD_OK) {
        fprintf(stderr, "c-embed: %s\n", dd_last_error());
        status = 2;
        goto done;
    }
    dd_result_size(result, &rf, &rv, &rh, &rw);
    for (i = 0; i < n; ++i) {
        char path[4096];
        FILE *f;
        snprintf(path, sizeof path, "%s%d.f32", argv[2], i);
        f = fopen(path, "wb");
        if (!f || fwrite(dd_result_depth(result, i), sizeof(float), (size_t)rw * (size_t)rh, f) != (size_t)rw * (size_t)rh) {
            fprintf(stderr, "c-embed: cannot write %s\n", path);
            status = 1;
        }
        if (f) fclose(f);
    }
    if (!status) printf("c-embed: %d views of %dx%d, scale %g, written to %s*.f32\n", n, rw, rh, dd_result_scale(result), argv[2]);
done:
    dd_result_free(result);
    for (i = 0; i < n; ++i) {
        stbi_image_free(pixels[i]);
        free(lidar[i]);
    }
    free(views);
    free(pixels);
    free(lidar);
    dd_model_free(model);
    return status;
}
