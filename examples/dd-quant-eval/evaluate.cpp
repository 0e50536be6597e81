#include "evaluate.h"

#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "requantize.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

namespace ddqe {

namespace {

// The scratch directory of the variant in progress, for the signal handler: a 2 GB temporary
// model must not outlive an interrupted run. Plain char arrays: the handler may only unlink.
char g_scratch[3][4096];

extern "C" void remove_scratch_and_exit(int sig) {
    if (g_scratch[0][0]) {
        unlink(g_scratch[1]);
        unlink(g_scratch[2]);
        rmdir(g_scratch[0]);
    }
    signal(sig, SIG_DFL);
    raise(sig);
}

// A fresh directory under $TMPDIR (or /tmp), removed with its contents however we leave.
class ScratchDir {
public:
    ScratchDir() {
        const char* base = std::getenv("TMPDIR");
        std::string tmpl = std::string(base && *base ? base : "/tmp") + "/dd-quant-eval-XXXXXX";
        if (!mkdtemp(tmpl.data())) dd::fail("%s: cannot create a temporary directory (set TMPDIR)", tmpl.c_str());
        path_ = tmpl;
        const std::string files[3] = {path_, model(), model() + ".tmp"};  // GgufWriter writes .tmp, renames
        for (int i = 0; i < 3; ++i) std::snprintf(g_scratch[i], sizeof g_scratch[i], "%s", files[i].c_str());
        for (int sig : {SIGINT, SIGTERM, SIGHUP}) signal(sig, remove_scratch_and_exit);
    }
    ~ScratchDir() {
        g_scratch[0][0] = 0;
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    std::string model() const { return path_ + "/model.gguf"; }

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
    q.out = dir.model();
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
