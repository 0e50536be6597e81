#include "evaluate.h"

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "requantize.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

namespace ddqe {

namespace {

// A fresh directory under $TMPDIR (or /tmp), removed with its contents however we leave.
class ScratchDir {
public:
    ScratchDir() {
        const char* base = std::getenv("TMPDIR");
        std::string tmpl = std::string(base && *base ? base : "/tmp") + "/dd-quant-eval-XXXXXX";
        if (!mkdtemp(tmpl.data())) dd::fail("%s: cannot create a temporary directory (set TMPDIR)", tmpl.c_str());
        path_ = tmpl;
    }
    ~ScratchDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    const std::string& path() const { return path_; }

private:
    std::string path_;
};

} // namespace

dd::RunResult timed_run(const dd::GgufFile& model, const EvalContext& ctx, EvalRow* row) {
    const auto t0 = std::chrono::steady_clock::now();
    dd::RunResult r = dd::run_clip(model, *ctx.hp, *ctx.clip, ctx.run);
    row->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    row->activation_peak = r.peak_activation_bytes;
    row->file_bytes = model.file_size();
    return r;
}

EvalRow evaluate(const Variant& v, const EvalContext& ctx, const Reference& ref) {
    ScratchDir dir;
    dd::RequantizeOptions q;
    q.in = ctx.model_path;
    q.out = dir.path() + "/model.gguf";
    q.log = nullptr;
    if (v.kind == VariantKind::Type) q.type = v.type;
    else q.requested = [&v](const std::string& name) { return v.requested(name); };
    dd::requantize_model(q);

    EvalRow row;
    row.variant = v;
    std::unique_ptr<dd::GgufFile> model = dd::GgufFile::open(q.out);
    row.size = stored_size(*model);
    const dd::RunResult r = timed_run(*model, ctx, &row);
    row.error = compare_outputs(r, ref);
    row.has_error = true;
    return row;
}

} // namespace ddqe
