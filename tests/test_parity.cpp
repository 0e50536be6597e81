// End-to-end network parity: dd-parity converts each committed fixture checkpoint, runs the
// whole network on CPU in F32 and compares every intermediate with the upstream PyTorch
// tensors (scale-aware relative error <= 1e-4).
#include <doctest/doctest.h>

#include <string>

#include "test_util.h"

namespace {

void check_fixture(const char* name, const char* expect_count) {
    std::string out;
    const int status = ddtest::run_command(ddtest::tool("dd-parity") + " " + ddtest::data_dir() + "/" + name + " --threads 2", &out);
    INFO(out);
    CHECK(status == 0);
    CHECK(out.find(std::string(expect_count) + " tensors compared, 0 over tolerance") != std::string::npos);
    CHECK(out.find("FAIL") == std::string::npos);
}

} // namespace

TEST_CASE("drivingdepth-tiny: every intermediate, the ROE scale and the final outputs match upstream") { check_fixture("drivingdepth-tiny", "56"); }

TEST_CASE("da3-nested-tiny: the official DA3 nested pipeline (camera decoder, metric scaling, LSQ, sky cap) matches") { check_fixture("da3-nested-tiny", "31"); }

TEST_CASE("dd-parity reports a missing fixture as an error") {
    std::string out;
    const int status = ddtest::run_command(ddtest::tool("dd-parity") + " /nonexistent-fixture", &out);
    CHECK(status != 0);
    CHECK(out.find("dd-parity: /nonexistent-fixture/config.json: cannot open") != std::string::npos);
}
