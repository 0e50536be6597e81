#include "convert.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include <memory>
#include <set>

#include "checkpoint.h"
#include "layout.h"
#include "model/tensor_names.h"
#include "presets.h"
#include "sha256.h"
#include "tensor/error.h"
#include "tensor/file_target.h"
#include "tensor/gguf.h"
#include "model/tensor_inventory.h"
#include "tensor_stream.h"
#include "upstream_config.h"

namespace dd {

namespace {

bool file_exists(const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string dir_of(const std::string& p) {
    size_t s = p.rfind('/');
    return s == std::string::npos ? "." : p.substr(0, s);
}

struct Resolved {
    ModelConfig mc;
    std::string source;       // where the hyper-parameters came from, for messages
    std::string config_file;  // the config.json read, if any
};

// A checkpoint path that names no readable file is reported as such, before anything is
// guessed from it (such as a config.json beside it).
void check_input_file(const std::string& p) {
    struct stat st;
    if (::stat(p.c_str(), &st) != 0) fail("%s: cannot open: %s", p.c_str(), std::strerror(errno));
    if (S_ISDIR(st.st_mode)) fail("%s: is a folder; expected a .safetensors checkpoint file", p.c_str());
    if (!S_ISREG(st.st_mode)) fail("%s: not a regular file; expected a .safetensors checkpoint file", p.c_str());
    char magic[4] = {};
    if (FILE* f = std::fopen(p.c_str(), "rb")) {
        const size_t got = std::fread(magic, 1, 4, f);
        std::fclose(f);
        if (got == 4 && std::memcmp(magic, "GGUF", 4) == 0)
            fail("%s: is already a GGUF model; dd-convert reads upstream .safetensors checkpoints (dd-quantize "
                 "changes a GGUF file's types)", p.c_str());
    }
}

Resolved resolve_hparams(const ConvertOptions& o) {
    if (!o.config.empty() && !o.preset.empty()) fail("--config and --preset are alternatives; give one");
    if (!o.preset.empty()) return {{preset_hparams(o.preset), o.preset}, "preset " + o.preset, ""};
    std::string cfg = o.config;
    if (cfg.empty() && !o.random) {
        const std::string guess = dir_of(o.input) + "/config.json";
        if (file_exists(guess)) cfg = guess;
    }
    if (cfg.empty()) {
        std::string list;
        for (const std::string& p : preset_names()) list += (list.empty() ? "" : ", ") + p;
        fail("%s: no hyper-parameters: pass --config CONFIG.json or --preset NAME (%s)",
             o.random ? "--random" : o.input.c_str(), list.c_str());
    }
    return {config_from_file(cfg), cfg, cfg};
}

size_t count_with_prefix(const Checkpoint& ck, const std::string& gguf_prefix) {
    size_t n = 0;
    for (const auto& e : ck.tensors()) {
        MappedName m = map_upstream_name(e.first);
        if (m.status == NameStatus::Mapped && m.gguf.compare(0, gguf_prefix.size(), gguf_prefix) == 0) n++;
    }
    return n;
}

void note(ConvertReport& r, FILE* log, const std::string& s) {
    r.notes.push_back(s);
    if (log) std::fprintf(log, "note: %s\n", s.c_str());
}

// Optional parts follow the checkpoint where that is unambiguous: a DrivingDepth config on a
// file without any adapter / pixel-scale tensors gives plain DA3 nested (as the upstream runner
// behaves: S_pix = 1), and a camera decoder present in the file is kept (DA3 nested mode).
void reconcile_parts(HParams& hp, const Checkpoint& ck, ConvertReport& r, FILE* log) {
    const size_t dd_parts = count_with_prefix(ck, "adapter.") + count_with_prefix(ck, "pixscale_head.");
    if ((hp.adapter.present || hp.pixscale_head.present) && dd_parts == 0) {
        hp.adapter = AdapterParams{};
        hp.pixscale_head = DptParams{};
        note(r, log, "the checkpoint has no adapter or pixel-scale head tensors: writing a plain DA3-nested model "
                     "(S_pix = 1)");
    }
    const size_t dec = count_with_prefix(ck, "cam_dec.");
    if (!hp.cam_dec.present && dec > 0) {
        hp.cam_dec.present = true;
        hp.cam_dec.dim_in = hp.anyview.embed_dim * (hp.anyview.cat_token ? 2 : 1);
        note(r, log, strfmt("keeping the camera decoder (%zu tensors) for the DA3 nested mode", dec));
    } else if (hp.cam_dec.present && dec == 0) {
        hp.cam_dec = CamDecParams{};
        note(r, log, "the checkpoint has no camera decoder: leaving it out");
    }
}

bool float_dtype(StDType t) {
    return t == StDType::F32 || t == StDType::F16 || t == StDType::BF16 || t == StDType::F64;
}

std::string examples(const std::vector<std::string>& v) {
    std::string r;
    for (size_t i = 0; i < v.size() && i < 3; i++) r += (i ? ", '" : "'") + v[i] + "'";
    if (v.size() > 3) r += ", ...";
    return r;
}

// Every expected tensor present with its exact shape and a float dtype; nothing unexpected.
void check_against(const std::vector<TensorSpec>& specs, const Checkpoint& ck, const std::string& hp_source,
                   bool allow_unexpected, FILE* log, ConvertReport& r) {
    std::vector<std::string> missing;
    std::string first_missing_origin;
    std::set<std::string> expected;
    for (const TensorSpec& s : specs) {
        expected.insert(s.key);
        const CheckpointTensor* c = ck.find(s.key);
        if (!c) {
            if (missing.empty()) first_missing_origin = s.origin;
            missing.push_back(s.key);
            continue;
        }
        const SafetensorsTensor& t = *c->t;
        if (t.shape != s.shape)
            fail("%s: tensor '%s' has shape %s, but the hyper-parameters give %s (%s; from %s)",
                 ck.path_of(*c).c_str(), t.name.c_str(), t.shape_str().c_str(), shape_string(s.shape).c_str(),
                 s.origin.c_str(), hp_source.c_str());
        if (!float_dtype(t.dtype))
            fail("%s: tensor '%s' has dtype %s; weights must be F32, F16, BF16 or F64", ck.path_of(*c).c_str(),
                 t.name.c_str(), st_dtype_name(t.dtype));
    }
    const std::string& main = ck.files().front()->path();
    if (!missing.empty())
        fail("%s: %zu tensor%s required by the hyper-parameters %s missing: %s (%s; from %s)", main.c_str(),
             missing.size(), missing.size() == 1 ? "" : "s", missing.size() == 1 ? "is" : "are",
             examples(missing).c_str(), first_missing_origin.c_str(), hp_source.c_str());
    std::vector<std::string> unexpected;
    for (const auto& e : ck.tensors()) {
        if (expected.count(e.first)) continue;
        if (map_upstream_name(e.first).status == NameStatus::Skipped) r.skipped_official++;
        else unexpected.push_back(e.second.t->name);
    }
    if (!unexpected.empty() && allow_unexpected) {
        r.skipped_unexpected = unexpected.size();
        for (const std::string& n : unexpected)
            if (log) std::fprintf(log, "skipping unexpected tensor '%s' (--allow-unexpected)\n", n.c_str());
        return;
    }
    if (!unexpected.empty())
        fail("%s: %zu tensor%s not part of the model described by %s: %s (wrong --config or --preset? "
             "--allow-unexpected skips them)", main.c_str(),
             unexpected.size(), unexpected.size() == 1 ? " is" : "s are", hp_source.c_str(),
             examples(unexpected).c_str());
}

} // namespace

ConvertReport convert_model(const ConvertOptions& o) {
    if (o.out.empty() && !o.dry_run) fail("no output file: pass --out OUT.gguf");
    if (!o.random && o.input.empty()) fail("no input checkpoint given");
    std::vector<std::string> paths;  // the checkpoint parts, in order
    if (!o.random) {
        paths.push_back(o.input);
        paths.insert(paths.end(), o.merges.begin(), o.merges.end());
        for (const std::string& p : paths) check_input_file(p);
    }
    ConvertReport r;
    Resolved res = resolve_hparams(o);
    HParams& hp = res.mc.hp;
    std::vector<std::string> read = paths;
    if (!res.config_file.empty()) read.push_back(res.config_file);
    for (const std::string& p : read)
        if (!o.out.empty() && (p == o.out || same_file(p, o.out)))
            fail("%s: the output would overwrite an input (%s)", o.out.c_str(), p.c_str());

    std::unique_ptr<Checkpoint> ck;
    if (!o.random) {
        ck = std::make_unique<Checkpoint>(paths);
        reconcile_parts(hp, *ck, r, o.log);
    }
    validate_hparams(hp, res.source);
    const std::vector<TensorSpec> specs = model_tensors(hp);
    if (ck) {
        check_against(specs, *ck, res.source, o.allow_unexpected, o.log, r);
        r.supplied = ck->supplied();
        if (ck->files().size() > 1)
            for (size_t i = 0; i < ck->files().size(); i++)
                note(r, o.log, strfmt("%s supplies %zu tensors (%zu of its keys replaced by later inputs)",
                                      ck->files()[i]->path().c_str(), r.supplied[i], ck->replaced()[i]));
        if (r.skipped_official && o.log)
            std::fprintf(o.log, "skipped %zu official-only tensors (gs_head, DualDPT aux branch)\n", r.skipped_official);
    }

    // Metadata: the hash covers every input, in order, so the file names its exact sources.
    hp.converter_version = kConverterVersion;
    hp.source_sha256.clear();
    if (ck && !o.dry_run)
        for (const auto& f : ck->files()) {
            if (o.log) std::fprintf(o.log, "hashing %s\n", f->path().c_str());
            hp.source_sha256 += (hp.source_sha256.empty() ? "" : ",") + sha256_file(f->path());
        }
    r.name = res.mc.name.empty() ? "drivingdepth" : res.mc.name;
    if (o.random) r.name += strfmt(" (random weights, seed %llu)", (unsigned long long)o.seed);

    GgufWriter w;
    w.set_str("general.architecture", "drivingdepth");
    w.set_str("general.name", r.name);
    write_hparams(w, hp);
    w.set_str("drivingdepth.file_type", dtype_name(o.type));

    uint64_t total = 0;
    std::vector<std::pair<std::vector<int64_t>, TypeChoice>> plan;
    for (const TensorSpec& s : specs) {
        std::vector<int64_t> ne = gguf_ne(s.kind, s.shape);
        TypeChoice c = choose_type(s.gguf, ne, o.type, o.keeps);
        total += tensor_bytes(c.type, ne);
        plan.emplace_back(std::move(ne), c);
    }
    Progress progress(total, o.log == nullptr);
    for (size_t i = 0; i < specs.size(); i++) {
        const TensorSpec& s = specs[i];
        const auto& [ne, c] = plan[i];
        FloatReader read = o.random ? random_reader(s, o.seed) : source_reader(s.kind, *ck->find(s.key)->t);
        const std::string source = o.random ? "random " + s.key : ck->path_of(*ck->find(s.key)) + ": tensor '" + s.key + "'";
        w.add_tensor(s.gguf, c.type, int(ne.size()), ne.data(), stream_tensor(c.type, ne, read, &progress, s.gguf, source));
        r.summary.add(c.type, c.reason, s.numel(), tensor_bytes(c.type, ne));
    }
    if (!o.dry_run) w.write(o.out);
    progress.finish();
    r.hp = hp;
    r.tensors = specs.size();
    return r;
}

} // namespace dd
