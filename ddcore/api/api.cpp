// The C entry points: argument checks, C++ exceptions → status codes + a per-thread message.
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <string>

#include "api_clip.h"
#include "dd.h"
#include "model/hparams.h"
#include "model/weight_check.h"
#include "pipeline/preprocess.h"
#include "pipeline/runner.h"
#include "tensor/backend.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

struct dd_model {
    std::unique_ptr<dd::GgufFile> file;
    dd::HParams hp;
    dd::PrecomputedTables tables;  // positional embeddings at the input size, once per load
    int threads = 0;
    std::string backend;                  // make_backend name: "cpu", "cuda", "cuda:bf16", ...
    std::unique_ptr<dd::Backend> device;  // a GPU backend, kept so its weights stay uploaded
    std::mutex device_mutex;              // runs on it take turns (one stream)
};

struct dd_result {
    dd::RunResult r;
    dd::ClipData clip;  // the preprocessed inputs (images, cameras, LiDAR at model size)
};

namespace {

thread_local std::string g_last_error;

dd_status set_error(dd_status s, const std::string& msg) {
    g_last_error = msg;
    return s;
}

// Runs fn, mapping exceptions to status codes; `general` is the code of an unclassified error.
template <class F>
dd_status guarded(dd_status general, F fn) {
    try {
        fn();
        g_last_error.clear();
        return DD_OK;
    } catch (const dd::Error& e) {
        switch (e.kind()) {
        case dd::ErrorKind::Model: return set_error(DD_ERR_MODEL, e.what());
        case dd::ErrorKind::Cancelled: return set_error(DD_ERR_CANCELLED, e.what());
        case dd::ErrorKind::Backend: return set_error(DD_ERR_BACKEND, e.what());
        case dd::ErrorKind::Internal: return set_error(DD_ERR_INTERNAL, e.what());
        case dd::ErrorKind::General: return set_error(general, e.what());
        }
        return set_error(general, e.what());
    } catch (const std::bad_alloc&) {
        return set_error(DD_ERR_INTERNAL, "out of memory");
    } catch (const std::exception& e) {
        return set_error(DD_ERR_INTERNAL, std::string("internal error: ") + e.what());
    }
}

// The make_backend name for the params' backend and precision, or an error status.
dd_status resolve_backend(const dd_model_params& p, std::string* name) {
    if (int(p.precision) < 0 || int(p.precision) > 3)
        return set_error(DD_ERR_INVALID_ARGUMENT, dd::strfmt("dd_model_load: params.precision %d is not a dd_precision", int(p.precision)));
    bool cuda = false;
    std::string why;
    switch (p.backend) {
    case DD_BACKEND_CPU: break;
    case DD_BACKEND_CUDA:
        if (!dd::cuda_available(&why)) return set_error(DD_ERR_BACKEND, "dd_model_load: CUDA backend unavailable: " + why);
        cuda = true;
        break;
    case DD_BACKEND_AUTO: cuda = dd::cuda_available(nullptr); break;
    default:
        return set_error(DD_ERR_INVALID_ARGUMENT, dd::strfmt("dd_model_load: params.backend %d is not a dd_backend", int(p.backend)));
    }
    if (!cuda) {
        if (p.precision == DD_PRECISION_F16)
            return set_error(DD_ERR_BACKEND, "dd_model_load: the cpu backend computes in f32 or bf16 (precision f16 needs CUDA)");
        *name = p.precision == DD_PRECISION_BF16 ? "cpu:bf16" : "cpu";
        return DD_OK;
    }
    if (p.gpu_device < 0) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_model_load: params.gpu_device is negative");
    *name = p.precision == DD_PRECISION_F32 ? "cuda" : p.precision == DD_PRECISION_F16 ? "cuda:f16" : "cuda:bf16";
    return DD_OK;
}

bool view_ok(const dd_result* r, int view) { return r && view >= 0 && view < r->r.T * r->r.V; }

const float* view_map(const dd_result* r, const std::vector<float>& v, int view) {
    if (!view_ok(r, view) || v.empty()) return nullptr;
    return v.data() + size_t(view) * size_t(r->r.H) * size_t(r->r.W);
}

} // namespace

extern "C" {

const char* dd_version(void) { return "0.1.0"; }

const char* dd_last_error(void) { return g_last_error.c_str(); }

dd_model_params dd_model_default_params(void) {
    dd_model_params p;
    std::memset(&p, 0, sizeof p);
    p.struct_size = sizeof p;
    p.n_threads = 0;
    p.backend = DD_BACKEND_CPU;
    p.precision = DD_PRECISION_AUTO;
    p.gpu_device = 0;
    return p;
}

dd_run_params dd_run_default_params(void) {
    dd_run_params p;
    std::memset(&p, 0, sizeof p);
    p.struct_size = sizeof p;
    p.mode = DD_MODE_AUTO;
    return p;
}

dd_clip dd_clip_init(void) {
    dd_clip c;
    std::memset(&c, 0, sizeof c);
    c.struct_size = sizeof c;
    return c;
}

dd_status dd_model_load(const char* path, const dd_model_params* params, dd_model** out) {
    if (!out) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_model_load: out is NULL");
    *out = nullptr;
    if (!path) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_model_load: path is NULL");
    dd_model_params p = params ? *params : dd_model_default_params();
    if (params && params->struct_size != sizeof(dd_model_params))
        return set_error(DD_ERR_INVALID_ARGUMENT,
                         dd::strfmt("dd_model_load: params.struct_size is %u, this library expects %zu "
                                    "(initialise with dd_model_default_params)",
                                    params->struct_size, sizeof(dd_model_params)));
    std::string backend;
    if (dd_status st = resolve_backend(p, &backend); st != DD_OK) return st;
    return guarded(DD_ERR_MODEL, [&] {
        auto m = std::make_unique<dd_model>();
        m->file = dd::GgufFile::open(path);
        m->hp = dd::read_hparams(*m->file);
        dd::check_model_tensors(*m->file, m->hp);
        m->tables = dd::precompute_tables(*m->file, m->hp);
        m->threads = p.n_threads;
        m->backend = backend;
        if (backend != "cpu") m->device = dd::make_backend(backend, p.n_threads, p.gpu_device);
        *out = m.release();
    });
}

dd_status dd_model_get_info(const dd_model* model, dd_model_info* out) {
    if (!model || !out) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_model_get_info: model or out is NULL");
    if (out->struct_size != sizeof(dd_model_info))
        return set_error(DD_ERR_INVALID_ARGUMENT,
                         dd::strfmt("dd_model_get_info: out->struct_size is %u, expected %zu", out->struct_size,
                                    sizeof(dd_model_info)));
    return guarded(DD_ERR_INTERNAL, [&] {
        out->input_width = model->hp.pre.image_w;
        out->input_height = model->hp.pre.image_h;
        out->has_adapter = model->hp.has_drivingdepth();
        out->has_camera_decoder = model->hp.cam_dec.present;
        // Dominant type by bytes, and the parameter count.
        int64_t params = 0;
        size_t best = 0;
        std::string best_type = "f32";
        std::vector<std::pair<std::string, size_t>> bytes;
        for (const dd::GgufTensor& t : model->file->tensors()) {
            params += t.n_elements;
            const std::string name = dd::dtype_name(t.type);
            size_t* b = nullptr;
            for (auto& [n, v] : bytes)
                if (n == name) b = &v;
            if (!b) {
                bytes.push_back({name, 0});
                b = &bytes.back().second;
            }
            *b += t.nbytes;
            if (*b > best) {
                best = *b;
                best_type = name;
            }
        }
        out->n_parameters = params;
        std::snprintf(out->weight_type, sizeof out->weight_type, "%s", best_type.c_str());
        std::snprintf(out->name, sizeof out->name, "%s", model->file->get_str_or("general.name", "").c_str());
        std::snprintf(out->backend, sizeof out->backend, "%s", model->backend.c_str());
    });
}

void dd_model_free(dd_model* model) { delete model; }

dd_status dd_run(dd_model* model, const dd_clip* clip, const dd_run_params* params, dd_result** out) {
    if (!out) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_run: out is NULL");
    *out = nullptr;
    if (!model || !clip) return set_error(DD_ERR_INVALID_ARGUMENT, "dd_run: model or clip is NULL");
    if (clip->struct_size != sizeof(dd_clip))
        return set_error(DD_ERR_INVALID_ARGUMENT, dd::strfmt("dd_run: clip->struct_size is %u, expected %zu (use dd_clip_init)",
                                                             clip->struct_size, sizeof(dd_clip)));
    if (params && params->struct_size != sizeof(dd_run_params))
        return set_error(DD_ERR_INVALID_ARGUMENT,
                         dd::strfmt("dd_run: params->struct_size is %u, expected %zu (use dd_run_default_params)",
                                    params->struct_size, sizeof(dd_run_params)));
    const dd_run_params p = params ? *params : dd_run_default_params();
    return guarded(DD_ERR_INPUT, [&] {
        const dd::HParams& hp = model->hp;
        const dd::RawClip raw = dd::raw_clip_from_c(*clip);
        dd::ClipData data = dd::preprocess_clip(raw, hp.pre.image_w, hp.pre.image_h, hp.pre.mean, hp.pre.std,
                                                      hp.pre.min_depth, hp.pre.max_depth);
        dd::RunOptions ro;
        switch (p.mode) {
        case DD_MODE_AUTO: ro.mode = dd::RunMode::Auto; break;
        case DD_MODE_DRIVINGDEPTH: ro.mode = dd::RunMode::DrivingDepth; break;
        case DD_MODE_DA3_ROE: ro.mode = dd::RunMode::Da3Roe; break;
        case DD_MODE_DA3: ro.mode = dd::RunMode::Da3; break;
        default: dd::fail("dd_run: params.mode %d is not a dd_mode", int(p.mode));
        }
        ro.backend = model->backend;
        ro.shared_backend = model->device.get();
        ro.threads = model->threads;
        ro.tables = &model->tables;
        if (p.progress)
            ro.progress = [&](const std::string& stage, double f) { return p.progress(stage.c_str(), float(f), p.progress_user) != 0; };
        auto res = std::make_unique<dd_result>();
        std::unique_lock<std::mutex> turn(model->device_mutex, std::defer_lock);
        if (model->device) turn.lock();
        res->r = dd::run_clip(*model->file, hp, data, ro);
        res->clip = std::move(data);
        *out = res.release();
    });
}

void dd_result_free(dd_result* r) { delete r; }

void dd_result_size(const dd_result* r, int* frames, int* views, int* height, int* width) {
    if (frames) *frames = r ? r->r.T : 0;
    if (views) *views = r ? r->r.V : 0;
    if (height) *height = r ? r->r.H : 0;
    if (width) *width = r ? r->r.W : 0;
}

dd_mode dd_result_mode(const dd_result* r) {
    if (!r) return DD_MODE_AUTO;
    switch (r->r.mode) {
    case dd::RunMode::DrivingDepth: return DD_MODE_DRIVINGDEPTH;
    case dd::RunMode::Da3Roe: return DD_MODE_DA3_ROE;
    case dd::RunMode::Da3: return DD_MODE_DA3;
    default: return DD_MODE_AUTO;
    }
}

const float* dd_result_depth(const dd_result* r, int view) { return r ? view_map(r, r->r.depth, view) : nullptr; }
const float* dd_result_confidence(const dd_result* r, int view) { return r ? view_map(r, r->r.depth_conf, view) : nullptr; }
const float* dd_result_pix_scale(const dd_result* r, int view) { return r ? view_map(r, r->r.pix_scale, view) : nullptr; }
const float* dd_result_pix_confidence(const dd_result* r, int view) { return r ? view_map(r, r->r.pix_conf, view) : nullptr; }

const uint8_t* dd_result_sky_mask(const dd_result* r, int view) {
    if (!view_ok(r, view)) return nullptr;
    return r->r.sky_mask.data() + size_t(view) * size_t(r->r.H) * size_t(r->r.W);
}

float dd_result_scale(const dd_result* r) { return r ? r->r.scale : 0.0f; }
float dd_result_sky_depth(const dd_result* r) { return r ? r->r.sky_depth : 0.0f; }
const char* dd_result_mode_reason(const dd_result* r) { return r ? r->r.mode_reason.c_str() : ""; }
const float* dd_result_prior_depth(const dd_result* r, int view) { return r ? view_map(r, r->r.prior_depth, view) : nullptr; }
const float* dd_result_lidar_depth(const dd_result* r, int view) { return r ? view_map(r, r->clip.sparse_depth, view) : nullptr; }

const uint8_t* dd_result_image(const dd_result* r, int view) {
    if (!view_ok(r, view)) return nullptr;
    return r->clip.rgb8.data() + size_t(view) * size_t(r->r.H) * size_t(r->r.W) * 3;
}

const float* dd_result_intrinsics(const dd_result* r, int view) {
    return view_ok(r, view) ? r->clip.K.data() + size_t(view) * 9 : nullptr;
}

const float* dd_result_world_to_cam(const dd_result* r, int view) {
    return view_ok(r, view) ? r->clip.w2c_absolute.data() + size_t(view) * 16 : nullptr;
}

int dd_result_stage_count(const dd_result* r) { return r ? int(r->r.stages.size()) : 0; }

const char* dd_result_stage_name(const dd_result* r, int i) {
    return r && i >= 0 && i < int(r->r.stages.size()) ? r->r.stages[size_t(i)].name.c_str() : nullptr;
}

double dd_result_stage_seconds(const dd_result* r, int i) {
    return r && i >= 0 && i < int(r->r.stages.size()) ? r->r.stages[size_t(i)].seconds : 0.0;
}
double dd_result_seconds(const dd_result* r) { return r ? r->r.network_seconds + r->r.post_seconds : 0.0; }
size_t dd_result_peak_bytes(const dd_result* r) { return r ? r->r.peak_activation_bytes : 0; }

} // extern "C"
