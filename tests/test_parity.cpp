// End-to-end network parity: dd-parity converts each committed fixture checkpoint, runs the
// whole network on CPU in F32 and compares every intermediate with the upstream PyTorch
// tensors (scale-aware relative error <= 1e-4).
#include <doctest/doctest.h>

#include <cstdio>
#include <string>

#include "test_util.h"

namespace {

std::string run_capture(const std::string& cmd, int* status) {
    std::string out;
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
    *status = pclose(p);
    return out;
}

std::string bin(const char* tool) {
    const char* d = std::getenv("DD_BIN_DIR");
    return std::string(d ? d : "build/bin") + "/" + tool;
}

void check_fixture(const char* name, const char* expect_count) {
    int status = -1;
    const std::string out = run_capture(bin("dd-parity") + " " + ddtest::data_dir() + "/" + name + " --threads 2", &status);
    INFO(out);
    CHECK(status == 0);
    CHECK(out.find(std::string(expect_count) + " tensors compared, 0 over tolerance") != std::string::npos);
    CHECK(out.find("FAIL") == std::string::npos);
}

} // namespace

TEST_CASE("drivingdepth-tiny: every intermediate, the ROE scale and the final outputs match upstream") { check_fixture("drivingdepth-tiny", "56"); }

TEST_CASE("da3-nested-tiny: the official DA3 nested pipeline (camera decoder, metric scaling, LSQ, sky cap) matches") { check_fixture("da3-nested-tiny", "31"); }

TEST_CASE("dd-parity reports a missing fixture as an error") {
    int status = 0;
    const std::string out = run_capture(bin("dd-parity") + " /nonexistent-fixture", &status);
    CHECK(status != 0);
    CHECK(out.find("dd-parity: /nonexistent-fixture/config.json: cannot open") != std::string::npos);
}
