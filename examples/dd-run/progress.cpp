#include "progress.h"

#include <cstdio>

#include <nlohmann/json.hpp>

namespace {

// One event per line. Paths and messages may hold bytes that are not UTF-8 (a file name, a
// quoted byte of a malformed clip.json): those become U+FFFD rather than an exception.
void json_line(const nlohmann::json& j) {
    std::fprintf(stderr, "%s\n", j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
}

} // namespace

void Progress::start_clip(const std::string& clip, int index, int count) {
    clip_ = clip;
    stage_.clear();
    t0_ = std::chrono::steady_clock::now();
    last_ = -1;
    last_pct_ = -1;
    if (style_ == ProgressStyle::Json)
        json_line({{"event", "clip"}, {"clip", clip}, {"index", index}, {"count", count}});
    else if (style_ != ProgressStyle::Quiet)
        std::fprintf(stderr, "[%d/%d] %s\n", index, count, clip.c_str());
}

void Progress::update(const std::string& stage, double fraction) {
    if (style_ == ProgressStyle::Quiet) return;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double eta = fraction > 0.02 ? elapsed * (1 - fraction) / fraction : -1;
    const int pct = int(fraction * 100);
    const bool new_stage = stage != stage_;
    stage_ = stage;
    if (style_ == ProgressStyle::Bar) {
        if (pct == last_pct_ && !new_stage && elapsed - last_ < 0.5) return;
        last_ = elapsed;
        last_pct_ = pct;
        const int width = 30, fill = int(fraction * width);
        std::fprintf(stderr, "\r  [%.*s%*s] %3d%%  %-20s %6.1fs", fill, "##############################", width - fill, "",
                     pct, stage.c_str(), elapsed);
        if (eta >= 0) std::fprintf(stderr, "  ETA %5.1fs", eta);
        std::fflush(stderr);
        return;
    }
    // Lines / JSON: one line per 10 % (stages interleave as the schedule walks the images).
    if (last_pct_ >= 0 && pct / 10 == last_pct_ / 10) return;
    last_pct_ = pct;
    if (style_ == ProgressStyle::Json) {
        nlohmann::json j{{"event", "progress"}, {"stage", stage}, {"fraction", fraction}, {"elapsed_s", elapsed}};
        if (eta >= 0) j["eta_s"] = eta;
        json_line(j);
    } else {
        std::fprintf(stderr, "  %3d%% %s, %.1fs elapsed%s\n", pct, stage.c_str(), elapsed,
                     eta >= 0 ? (", ETA " + std::to_string(int(eta + 0.5)) + "s").c_str() : "");
    }
}

void Progress::note(const std::string& text) {
    if (style_ == ProgressStyle::Quiet) return;
    if (style_ == ProgressStyle::Bar && last_pct_ >= 0) std::fprintf(stderr, "\n");
    if (style_ == ProgressStyle::Json) json_line({{"event", "note"}, {"text", text}});
    else std::fprintf(stderr, "  %s\n", text.c_str());
    last_pct_ = -1;
}

void Progress::error(const std::string& text) {
    if (style_ == ProgressStyle::Bar && last_pct_ >= 0) std::fprintf(stderr, "\n");
    last_pct_ = -1;
    if (style_ == ProgressStyle::Json) {
        nlohmann::json j{{"event", "error"}, {"message", text}};
        if (!clip_.empty()) j["clip"] = clip_;  // none yet: the arguments, the model
        json_line(j);
    } else {
        std::fprintf(stderr, "dd-run: %s\n", text.c_str());
    }
}

void Progress::finish_clip(double seconds) {
    if (style_ == ProgressStyle::Quiet) return;
    if (style_ == ProgressStyle::Json) {
        json_line({{"event", "done"}, {"clip", clip_}, {"seconds", seconds}});
        return;
    }
    if (style_ == ProgressStyle::Bar) std::fprintf(stderr, "\n");
    std::fprintf(stderr, "  done in %.1fs\n", seconds);
}
