// Progress on stderr for dd-run: a live bar on a terminal, plain lines otherwise, JSON lines
// with --json, nothing with --quiet. Elapsed time and an ETA from the fraction done.
#pragma once
#include <chrono>
#include <string>

enum class ProgressStyle { Quiet, Bar, Lines, Json };

class Progress {
public:
    explicit Progress(ProgressStyle style) : style_(style) {}
    void start_clip(const std::string& clip, int index, int count);
    void update(const std::string& stage, double fraction);  // fraction of the network done
    void note(const std::string& text);                      // one line, e.g. the chosen mode
    // The one error line ("dd-run: " + text), a JSON event with --json (with the clip, once one
    // has started); shown even with --quiet. Ends a live bar's line first.
    void error(const std::string& text);
    void finish_clip(double seconds);

private:
    ProgressStyle style_;
    std::string clip_, stage_;
    std::chrono::steady_clock::time_point t0_;
    double last_ = -1;
    int last_pct_ = -1;
};
