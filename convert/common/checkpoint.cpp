#include "checkpoint.h"

#include <cstdio>
#include <cstring>

#include "model/tensor_names.h"
#include "tensor/error.h"

namespace dd {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// A zip archive (torch.save since 1.6) or a raw pickle stream (protocol 2+ starts with 0x80).
bool looks_like_pickle(const std::string& path) {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    unsigned char b[4] = {0, 0, 0, 0};
    size_t n = std::fread(b, 1, 4, f);
    std::fclose(f);
    return (n == 4 && std::memcmp(b, "PK\x03\x04", 4) == 0) || (n >= 1 && b[0] == 0x80);
}

std::string stem_without_ext(const std::string& path) {
    size_t dot = path.rfind('.');
    size_t slash = path.rfind('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return path;
    return path.substr(0, dot);
}

} // namespace

void reject_pickle(const std::string& path) {
    const bool by_name = ends_with(path, ".pth") || ends_with(path, ".pt") || ends_with(path, ".ckpt") ||
                         ends_with(path, ".bin");
    if (!by_name && !looks_like_pickle(path)) return;
    const std::string out = stem_without_ext(path) + ".safetensors";
    fail("%s: PyTorch pickle checkpoints are not read (unpickling can run arbitrary code). Re-save it as "
         "safetensors with:\n"
         "  python3 -c \"import torch, safetensors.torch as st; sd = torch.load('%s', map_location='cpu', "
         "weights_only=True); sd = sd.get('model_state_dict', sd); st.save_file({k: v.detach().clone().contiguous() "
         "for k, v in sd.items() if isinstance(v, torch.Tensor)}, '%s')\"\n"
         "then convert %s",
         path.c_str(), path.c_str(), out.c_str(), out.c_str());
}

Checkpoint::Checkpoint(const std::vector<std::string>& paths) {
    for (size_t i = 0; i < paths.size(); i++) {
        reject_pickle(paths[i]);
        files_.push_back(SafetensorsFile::open(paths[i]));
        replaced_.push_back(0);
        const SafetensorsFile& f = *files_.back();
        std::map<std::string, std::string> raw_of;  // bare key -> key as stored, to catch clashes
        for (const SafetensorsTensor& t : f.tensors()) {
            const std::string bare = strip_model_prefix(t.name);
            auto [it, fresh] = raw_of.emplace(bare, t.name);
            if (!fresh)
                fail("%s: tensors '%s' and '%s' are the same parameter '%s' once the 'model.' prefix is removed",
                     f.path().c_str(), it->second.c_str(), t.name.c_str(), bare.c_str());
            auto prev = tensors_.find(bare);
            if (prev != tensors_.end()) {
                replaced_[prev->second.file]++;
                prev->second = {&t, i};
            } else {
                tensors_.emplace(bare, CheckpointTensor{&t, i});
            }
        }
    }
}

const CheckpointTensor* Checkpoint::find(const std::string& bare_key) const {
    auto it = tensors_.find(bare_key);
    return it == tensors_.end() ? nullptr : &it->second;
}

std::vector<size_t> Checkpoint::supplied() const {
    std::vector<size_t> n(files_.size(), 0);
    for (const auto& e : tensors_) n[e.second.file]++;
    return n;
}

} // namespace dd
