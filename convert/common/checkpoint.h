// The input side of a conversion: one or more safetensors files merged into one key space of
// bare upstream keys ("model." wrapper removed as the upstream runner does). A key present in
// several files is taken from the last one listed (so `HF.safetensors --merge dd.safetensors`
// lets the DrivingDepth file win), and the merge is reported per file.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "tensor/safetensors.h"

namespace dd {

struct CheckpointTensor {
    const SafetensorsTensor* t;
    size_t file;  // index into Checkpoint::files()
};

class Checkpoint {
public:
    // Opens every file (the first is the main input). Throws dd::Error naming the file.
    explicit Checkpoint(const std::vector<std::string>& paths);

    const std::vector<std::unique_ptr<SafetensorsFile>>& files() const { return files_; }
    const std::map<std::string, CheckpointTensor>& tensors() const { return tensors_; }
    const CheckpointTensor* find(const std::string& bare_key) const;
    const std::string& path_of(const CheckpointTensor& t) const { return files_[t.file]->path(); }
    // Per file: how many of the final tensors it supplies, and how many of its keys a later
    // file replaced.
    std::vector<size_t> supplied() const;
    const std::vector<size_t>& replaced() const { return replaced_; }

private:
    std::vector<std::unique_ptr<SafetensorsFile>> files_;
    std::map<std::string, CheckpointTensor> tensors_;
    std::vector<size_t> replaced_;
};

// If `path` is a PyTorch pickle (.pth/.pt/.ckpt/.bin, or a zip/pickle by its first bytes),
// throws dd::Error with the one-line Python command that re-saves it as safetensors. We never
// unpickle: pickle can run arbitrary code.
void reject_pickle(const std::string& path);

} // namespace dd
