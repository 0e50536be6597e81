/* The C API from plain C99 (built with -std=c99 -pedantic -Wall -Wextra -Werror against the
 * shared library): a synthetic clip through the tiny DrivingDepth model, error paths, struct
 * versioning, and two models on two threads giving the same bits as one run. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dd.h"

static int failures = 0;
#define EXPECT(cond)                                                                   \
    do {                                                                               \
        if (!(cond)) {                                                                 \
            fprintf(stderr, "%s:%d: expected %s (last error: %s)\n", __FILE__, __LINE__, \
                    #cond, dd_last_error());                                           \
            ++failures;                                                                \
        }                                                                              \
    } while (0)

enum { T = 2, V = 6, W = 70, H = 42 };

static unsigned char pixels[T * V][H * W * 3];
static float sparse[T * V][H * W];
static dd_view views[T * V];

/* Frees a model after checking which backend dd_model_get_info reports for it. */
static void expect_backend_and_free(dd_model *m, const char *want) {
    dd_model_info info;
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    EXPECT(dd_model_get_info(m, &info) == DD_OK);
    EXPECT(strcmp(info.backend, want) == 0);
    dd_model_free(m);
}

/* A ring of cameras looking outwards with a textured image and a few LiDAR pixels each. */
static void make_clip(dd_clip *clip) {
    int s, i;
    for (s = 0; s < T * V; ++s) {
        const int t = s / V, v = s % V;
        const float a = 6.2831853f * (float)v / (float)V;
        dd_view *d = &views[s];
        for (i = 0; i < H * W * 3; ++i) pixels[s][i] = (unsigned char)((i * 7 + s * 13) % 251);
        for (i = 0; i < H * W; ++i) sparse[s][i] = (i % 37 == 0) ? 5.0f + (float)(i % 11) : 0.0f;
        memset(d, 0, sizeof *d);
        d->pixels = pixels[s];
        d->width = W;
        d->height = H;
        d->format = DD_PIXEL_RGB8;
        d->K[0] = 50.0f; d->K[2] = W / 2.0f; d->K[4] = 50.0f; d->K[5] = H / 2.0f; d->K[8] = 1.0f;
        d->pose[0] = cosf(a); d->pose[2] = sinf(a); d->pose[3] = 0.0f;
        d->pose[5] = 1.0f;
        d->pose[8] = -sinf(a); d->pose[10] = cosf(a); d->pose[11] = (float)t;
        d->pose[15] = 1.0f;
        d->convention = DD_POSE_CAM_TO_WORLD;
        d->sparse_depth = sparse[s];
    }
    *clip = dd_clip_init();
    clip->frames = T;
    clip->views = V;
    clip->images = views;
}

typedef struct {
    const char *path;
    dd_status status;
    float scale;
    float depth_sum;
} job;

static void *run_job(void *arg) {
    job *j = (job *)arg;
    dd_model *m = NULL;
    dd_result *r = NULL;
    dd_clip clip;
    dd_model_params mp = dd_model_default_params();
    int s, i;
    mp.n_threads = 1;
    make_clip(&clip);
    j->status = dd_model_load(j->path, &mp, &m);
    if (j->status != DD_OK) return NULL;
    j->status = dd_run(m, &clip, NULL, &r);
    if (j->status == DD_OK) {
        j->scale = dd_result_scale(r);
        j->depth_sum = 0;
        for (s = 0; s < T * V; ++s)
            for (i = 0; i < H * W; ++i) j->depth_sum += dd_result_depth(r, s)[i];
        dd_result_free(r);
    }
    dd_model_free(m);
    return NULL;
}

static int progress_calls = 0;
static int count_progress(const char *stage, float fraction, void *user) {
    (void)user;
    if (stage && fraction >= 0.0f && fraction <= 1.0f) ++progress_calls;
    return 1;
}
static int cancel_at_half(const char *stage, float fraction, void *user) {
    (void)stage;
    (void)user;
    return fraction < 0.5f;
}

int main(int argc, char **argv) {
    const char *model_path = argc > 1 ? argv[1] : "build/gguf/drivingdepth-tiny-f32.gguf";
    dd_model *m = NULL;
    dd_result *r = NULL;
    dd_clip clip;
    dd_model_params mp = dd_model_default_params();
    dd_run_params rp = dd_run_default_params();
    dd_model_info info;
    dd_status status;
    int fr = 0, vw = 0, h = 0, w = 0, s, i, finite = 1;

    EXPECT(strlen(dd_version()) > 0);

    /* Error paths: every one returns a code and a message, none crashes. */
    EXPECT(dd_model_load(NULL, &mp, &m) == DD_ERR_INVALID_ARGUMENT);
    EXPECT(strcmp(dd_last_error(), "dd_model_load: path is NULL") == 0);
    EXPECT(dd_model_load(model_path, &mp, NULL) == DD_ERR_INVALID_ARGUMENT);
    EXPECT(dd_model_load("/nonexistent/model.gguf", &mp, &m) == DD_ERR_MODEL);
    EXPECT(m == NULL);
    EXPECT(strstr(dd_last_error(), "/nonexistent/model.gguf") != NULL);
    mp.struct_size = 4;
    EXPECT(dd_model_load(model_path, &mp, &m) == DD_ERR_INVALID_ARGUMENT);
    EXPECT(strstr(dd_last_error(), "struct_size is 4") != NULL);
    mp = dd_model_default_params();
    mp.precision = DD_PRECISION_F16;
    EXPECT(dd_model_load(model_path, &mp, &m) == DD_ERR_BACKEND);
    EXPECT(strcmp(dd_last_error(), "dd_model_load: the cpu backend computes in f32 or bf16 (precision f16 needs CUDA)") == 0);
    mp.precision = DD_PRECISION_BF16;
    EXPECT(dd_model_load(model_path, &mp, &m) == DD_OK);
    if (m) expect_backend_and_free(m, "cpu:bf16");
    m = NULL;
    mp = dd_model_default_params();
    mp.backend = (dd_backend)7;
    EXPECT(dd_model_load(model_path, &mp, &m) == DD_ERR_INVALID_ARGUMENT);
    EXPECT(strcmp(dd_last_error(), "dd_model_load: params.backend 7 is not a dd_backend") == 0);
    mp = dd_model_default_params();
    mp.backend = DD_BACKEND_CUDA;
    /* Without a GPU (or a CUDA build) a clear DD_ERR_BACKEND; with one, a CUDA model. */
    status = dd_model_load(model_path, &mp, &m);
    if (status == DD_OK) {
        expect_backend_and_free(m, "cuda:bf16");
        m = NULL;
    } else {
        EXPECT(status == DD_ERR_BACKEND);
        EXPECT(strncmp(dd_last_error(), "dd_model_load: CUDA backend unavailable: ", 41) == 0);
    }
    mp = dd_model_default_params();

    /* Load and describe the model. */
    EXPECT(dd_model_load(model_path, &mp, &m) == DD_OK);
    if (!m) {
        fprintf(stderr, "cannot continue without the model\n");
        return 1;
    }
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    EXPECT(dd_model_get_info(m, &info) == DD_OK);
    EXPECT(info.input_width == W && info.input_height == H);
    EXPECT(info.has_adapter == 1);
    EXPECT(strcmp(info.weight_type, "f32") == 0);
    EXPECT(strcmp(info.backend, "cpu") == 0);

    /* Bad clips. */
    make_clip(&clip);
    EXPECT(dd_run(m, NULL, &rp, &r) == DD_ERR_INVALID_ARGUMENT);
    clip.struct_size = 1;
    EXPECT(dd_run(m, &clip, &rp, &r) == DD_ERR_INVALID_ARGUMENT);
    make_clip(&clip);
    views[3].width = 0;
    EXPECT(dd_run(m, &clip, &rp, &r) == DD_ERR_INPUT);
    EXPECT(strcmp(dd_last_error(), "clip.images[3]: image size 0x42 must be positive") == 0);
    EXPECT(r == NULL);
    make_clip(&clip);
    views[5].K[0] = NAN;
    EXPECT(dd_run(m, &clip, &rp, &r) == DD_ERR_INPUT);
    EXPECT(strcmp(dd_last_error(), "clip.images[5].K[0] is not a finite number") == 0);

    /* A good run with progress, then a cancelled one. */
    make_clip(&clip);
    rp.progress = count_progress;
    EXPECT(dd_run(m, &clip, &rp, &r) == DD_OK);
    EXPECT(progress_calls > 10);
    if (r) {
        dd_result_size(r, &fr, &vw, &h, &w);
        EXPECT(fr == T && vw == V && h == H && w == W);
        EXPECT(dd_result_mode(r) == DD_MODE_DRIVINGDEPTH);
        EXPECT(dd_result_scale(r) > 0.0f);
        EXPECT(dd_result_depth(r, T * V) == NULL);
        EXPECT(dd_result_depth(r, -1) == NULL);
        for (s = 0; s < T * V; ++s)
            for (i = 0; i < H * W; ++i) {
                const float d = dd_result_depth(r, s)[i];
                if (!(d > 0.0f) || !isfinite(d)) finite = 0;
            }
        EXPECT(finite);
        EXPECT(dd_result_pix_confidence(r, 0) != NULL);
        EXPECT(dd_result_sky_mask(r, 0) != NULL);
        dd_result_free(r);
        r = NULL;
    }
    rp.progress = cancel_at_half;
    EXPECT(dd_run(m, &clip, &rp, &r) == DD_ERR_CANCELLED);
    EXPECT(strcmp(dd_last_error(), "cancelled") == 0);
    dd_model_free(m);
    dd_result_free(NULL);
    dd_model_free(NULL);

    /* Two models on two threads at once = the same bits as one at a time. */
    {
        job solo = {0}, a = {0}, b = {0};
        pthread_t ta, tb;
        solo.path = a.path = b.path = model_path;
        run_job(&solo);
        pthread_create(&ta, NULL, run_job, &a);
        pthread_create(&tb, NULL, run_job, &b);
        pthread_join(ta, NULL);
        pthread_join(tb, NULL);
        EXPECT(solo.status == DD_OK && a.status == DD_OK && b.status == DD_OK);
        EXPECT(memcmp(&solo.depth_sum, &a.depth_sum, sizeof(float)) == 0);
        EXPECT(memcmp(&solo.depth_sum, &b.depth_sum, sizeof(float)) == 0);
        EXPECT(memcmp(&solo.scale, &a.scale, sizeof(float)) == 0);
    }
    if (failures) fprintf(stderr, "%d check(s) failed\n", failures);
    else printf("test_c_api: all checks passed\n");
    return failures ? 1 : 0;
}
