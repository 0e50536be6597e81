/*
 * dd.h — the C API of drivingdepth.cpp: metric depth for surround-view driving clips
 * (cameras + optional LiDAR) from one GGUF model file.
 *
 * Plain C99. Every function returns a dd_status (DD_OK = 0) or is infallible; on failure
 * dd_last_error() gives one sentence naming what was wrong. Nothing aborts on bad input.
 *
 * Typical use:
 *
 *     dd_model_params mp = dd_model_default_params();
 *     dd_model *model;
 *     if (dd_model_load("model.gguf", &mp, &model) != DD_OK) { puts(dd_last_error()); return 1; }
 *     dd_view views[6];            // fill image, K, pose per view (frame-major: t*V + v)
 *     dd_lidar sweep;              // optional: one sweep per frame
 *     dd_clip clip = dd_clip_init(); clip.frames = 1; clip.views = 6; clip.images = views;
 *     clip.lidar = &sweep;
 *     dd_result *res;
 *     dd_run_params rp = dd_run_default_params();
 *     if (dd_run(model, &clip, &rp, &res) == DD_OK) {
 *         const float *depth = dd_result_depth(res, 0);   // H*W metres, view 0
 *         ...
 *         dd_result_free(res);
 *     }
 *     dd_model_free(model);
 *
 * Thread safety: a dd_model is immutable after loading and may be used by several threads at
 * once (each dd_run has its own working memory); dd_last_error() is per thread. A dd_result
 * belongs to the caller and is independent of the model.
 *
 * Conventions: images are row-major with a caller-given row stride; image order inside a clip
 * is frame-major (index t*views + v) and the camera order is the ring order (neighbours are
 * adjacent; nuScenes: FRONT_LEFT, FRONT, FRONT_RIGHT, BACK_RIGHT, BACK, BACK_LEFT). Matrices
 * are row-major; camera axes are OpenCV's (x right, y down, z forward). Depth is in metres.
 */
#ifndef DD_H
#define DD_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define DD_API __declspec(dllexport)
#else
#define DD_API __attribute__((visibility("default")))
#endif

/* Bumped when a struct below changes layout; structs also carry their own size. */
#define DD_API_VERSION 1

typedef enum {
    DD_OK = 0,
    DD_ERR_INVALID_ARGUMENT = 1, /* null pointer, bad size, wrong struct_size */
    DD_ERR_INPUT = 2,            /* the clip cannot be used (sizes, non-finite values, no LiDAR, ...) */
    DD_ERR_MODEL = 3,            /* the model file is missing, not GGUF, truncated or cannot serve the clip */
    DD_ERR_CANCELLED = 4,        /* the progress callback returned 0 */
    DD_ERR_BACKEND = 5,          /* the requested backend is not available */
    DD_ERR_INTERNAL = 6
} dd_status;

typedef enum {
    DD_BACKEND_CPU = 0,
    DD_BACKEND_CUDA = 1,  /* needs a build with DD_CUDA and an NVIDIA GPU; else DD_ERR_BACKEND */
    DD_BACKEND_AUTO = 2   /* CUDA when this build has it and a GPU is present, else the CPU */
} dd_backend;

/* Arithmetic of the network. On CUDA, bf16/f16 round the matrix-product and attention
   operands to 16 bits (F32 sums), as the upstream bf16 runner. The CPU computes in f32 or bf16
   (the matrix products' operands rounded to bf16, F32 sums: vdpbf16ps on CPUs with
   AVX512_BF16; convolutions and attention stay f32); f16 on the CPU is DD_ERR_BACKEND. */
typedef enum {
    DD_PRECISION_AUTO = 0, /* f32 on the CPU, bf16 on CUDA */
    DD_PRECISION_F32 = 1,
    DD_PRECISION_BF16 = 2,
    DD_PRECISION_F16 = 3
} dd_precision;

typedef enum {
    DD_MODE_AUTO = 0,         /* drivingdepth if possible, else da3-roe with LiDAR, else da3 */
    DD_MODE_DRIVINGDEPTH = 1, /* adapter + pixel-scale head + ROE scale to the LiDAR */
    DD_MODE_DA3_ROE = 2,      /* DA3 prior (S_pix = 1) + ROE scale to the LiDAR */
    DD_MODE_DA3 = 3           /* no LiDAR: official DA3 nested metric scaling */
} dd_mode;

typedef enum { DD_PIXEL_RGB8 = 0, DD_PIXEL_RGB_F32 = 1 /* 0..1 */ } dd_pixel_format;
typedef enum { DD_POSE_CAM_TO_WORLD = 0, DD_POSE_WORLD_TO_CAM = 1 } dd_pose_convention;

typedef struct dd_model dd_model;
typedef struct dd_result dd_result;

/* Return 0 to cancel the run. stage names the part of the network running now. */
typedef int (*dd_progress_fn)(const char *stage, float fraction, void *user);

typedef struct {
    uint32_t struct_size; /* = sizeof(dd_model_params); set by dd_model_default_params */
    int n_threads;        /* <= 0: all cores */
    dd_backend backend;   /* default DD_BACKEND_CPU */
    dd_precision precision; /* default DD_PRECISION_AUTO */
    int gpu_device;       /* CUDA device index (default 0) */
} dd_model_params;

typedef struct {
    uint32_t struct_size; /* = sizeof(dd_run_params) */
    dd_mode mode;
    dd_progress_fn progress; /* may be NULL */
    void *progress_user;
} dd_run_params;

/* One camera image of any size with its calibration. */
typedef struct {
    const void *pixels;       /* width*height RGB pixels, rows `stride_bytes` apart */
    int width, height;
    int stride_bytes;         /* 0: tightly packed */
    dd_pixel_format format;
    float K[9];               /* pixel intrinsics for this image size */
    float pose[16];           /* 4x4, convention below */
    dd_pose_convention convention;
    const float *sparse_depth; /* optional width*height LiDAR depth (metres, 0 = none), used
                                  when the frame has no point cloud; NULL if absent */
} dd_view;

/* One LiDAR sweep: points in the sensor frame and the sensor-to-world pose. */
typedef struct {
    const float *points;      /* n_points records of `stride` floats, x y z first */
    size_t n_points;
    size_t stride;            /* floats per record, >= 3 (e.g. 5 for nuScenes .pcd.bin) */
    float sensor_to_world[16];
} dd_lidar;

typedef struct {
    uint32_t struct_size;     /* = sizeof(dd_clip) */
    int frames, views;
    const dd_view *images;    /* frames*views, frame-major */
    const dd_lidar *lidar;    /* frames sweeps, or NULL (per-view sparse_depth or no LiDAR) */
} dd_clip;

typedef struct {
    uint32_t struct_size;     /* = sizeof(dd_model_info) */
    int input_width, input_height;
    int has_adapter;          /* DrivingDepth adapter + pixel-scale head present */
    int has_camera_decoder;   /* official DA3 camera decoder present (da3 mode) */
    int64_t n_parameters;
    char weight_type[16];     /* dominant weight type, e.g. "f32", "q8_0" */
    char name[64];            /* general.name */
    char backend[16];         /* what runs the network: "cpu", "cpu:bf16", "cuda", "cuda:bf16", "cuda:f16" */
} dd_model_info;

DD_API const char *dd_version(void);
DD_API const char *dd_last_error(void);

DD_API dd_model_params dd_model_default_params(void);
DD_API dd_run_params dd_run_default_params(void);
DD_API dd_clip dd_clip_init(void);

DD_API dd_status dd_model_load(const char *path, const dd_model_params *params, dd_model **out);
DD_API dd_status dd_model_get_info(const dd_model *model, dd_model_info *out);
DD_API void dd_model_free(dd_model *model);

DD_API dd_status dd_run(dd_model *model, const dd_clip *clip, const dd_run_params *params, dd_result **out);
DD_API void dd_result_free(dd_result *result);

/* Result accessors. Maps are height*width floats per view at the model resolution,
   valid until dd_result_free; an out-of-range view index returns NULL. */
DD_API void dd_result_size(const dd_result *r, int *frames, int *views, int *height, int *width);
DD_API dd_mode dd_result_mode(const dd_result *r);
DD_API const float *dd_result_depth(const dd_result *r, int view);        /* final metric depth */
DD_API const float *dd_result_confidence(const dd_result *r, int view);   /* DualDPT confidence, 1 in sky */
DD_API const float *dd_result_pix_scale(const dd_result *r, int view);    /* S_pix (1 without the head) */
DD_API const float *dd_result_pix_confidence(const dd_result *r, int view); /* C, NULL without the head */
DD_API const uint8_t *dd_result_sky_mask(const dd_result *r, int view);  /* 1 = sky */
DD_API const float *dd_result_prior_depth(const dd_result *r, int view);  /* D_prior (relative units) */
DD_API float dd_result_scale(const dd_result *r);                         /* s_g or the DA3 LSQ scale */
DD_API float dd_result_sky_depth(const dd_result *r);                     /* value written into sky pixels */
DD_API const char *dd_result_mode_reason(const dd_result *r);             /* why this mode was used */

/* The inputs as the model saw them, for writing outputs and point clouds. */
DD_API const uint8_t *dd_result_image(const dd_result *r, int view);      /* height*width*3 RGB8, resized */
DD_API const float *dd_result_lidar_depth(const dd_result *r, int view);  /* input LiDAR at model size, NULL if none */
DD_API const float *dd_result_intrinsics(const dd_result *r, int view);   /* 3x3, scaled to the model size */
DD_API const float *dd_result_world_to_cam(const dd_result *r, int view); /* 4x4 absolute (not clip-normalised) */

/* Network time per stage ("any-view backbone", "adapter", ...). */
DD_API int dd_result_stage_count(const dd_result *r);
DD_API const char *dd_result_stage_name(const dd_result *r, int i);
DD_API double dd_result_stage_seconds(const dd_result *r, int i);
DD_API double dd_result_seconds(const dd_result *r);                      /* network + post-processing */
DD_API size_t dd_result_peak_bytes(const dd_result *r);                   /* activation arena */

#ifdef __cplusplus
}
#endif
#endif /* DD_H */
