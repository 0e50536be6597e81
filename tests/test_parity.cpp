// End-to-end network parity: dd-parity converts each committed fixture checkpoint, runs the
// whole network on CPU in F32 and compares every intermediate with the upstream PyTorch
// tensors (scale-aware relative error <= 1e-4).
#include <doctest/doctest.h>

#include <set>
#include <sstream>
#include <string>
#include <vector>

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

TEST_CASE("dd-parity --backend cpu:bf16: the network within 5e-2 of upstream, thresholded outputs flip at few pixels") {
    std::string out;
    const int status = ddtest::run_command(ddtest::tool("dd-parity") + " " + ddtest::data_dir() +
                                               "/drivingdepth-tiny --backend cpu:bf16 --tol 5e-2 --threads 2", &out);
    INFO(out);
    CHECK(status == 1);  // the masks differ somewhere
    CHECK(out.find("(backend cpu:bf16): 56 tensors compared") != std::string::npos);
    // Rows: | name | shape | max abs err | rel err | P % | ok/FAIL |. Only the outputs that
    // threshold the sky probability may fail, and only at a small fraction of their pixels.
    const std::set<std::string> thresholded = {"nested.non_sky_mask", "roe.align_mask", "output.sky_mask",
                                               "output.depth", "output.depth_conf"};
    std::istringstream lines(out);
    int rows = 0, failed = 0;
    for (std::string line; std::getline(lines, line);) {
        if (line.rfind("| ", 0) != 0 || line.rfind("| tensor", 0) == 0) continue;
        std::vector<std::string> col;
        std::istringstream cells(line.substr(2));
        for (std::string c; std::getline(cells, c, '|');) col.push_back(c.substr(c.find_first_not_of(' ')));
        REQUIRE(col.size() >= 6);
        ++rows;
        if (col[5].rfind("FAIL", 0) != 0) continue;
        ++failed;
        CHECK_MESSAGE(thresholded.count(col[0].substr(0, col[0].find(' '))) == 1, line);
        CHECK_MESSAGE(std::stod(col[4]) < 1.0, line);  // percent of the elements
    }
    CHECK(rows == 56);
    CHECK(failed >= 1);
}

TEST_CASE("dd-parity reports a missing fixture as an error") {
    std::string out;
    const int status = ddtest::run_command(ddtest::tool("dd-parity") + " /nonexistent-fixture", &out);
    CHECK(status != 0);
    CHECK(out.find("dd-parity: /nonexistent-fixture/config.json: cannot open") != std::string::npos);
}

TEST_CASE("dd-parity refuses a broken config.json and a model that cannot make the fixture's outputs") {
    ddtest::TempDir dir("dd-parity-test");
    ddtest::write_text(dir.file("config.json"), "[]");
    std::string out;
    CHECK(ddtest::run_command(ddtest::tool("dd-parity") + " " + dir.path, &out) == 1);
    CHECK(out == "dd-parity: " + dir.path + "/config.json: runtime: cannot use at() with array (expected integers "
                 "runtime.T_frames, V_views, H and W)\n");
    ddtest::write_text(dir.file("config.json"), "{\"runtime\": ");
    CHECK(ddtest::run_command(ddtest::tool("dd-parity") + " " + dir.path, &out) == 1);
    CHECK(out == "dd-parity: " + dir.path + "/config.json: parse error at line 1, column 13: syntax error while "
                 "parsing value - unexpected end of input; expected '[', '{', or a literal\n");

    const std::string fixture = ddtest::data_dir() + "/drivingdepth-tiny";
    const std::string da3 = ddtest::build_dir() + "/gguf/da3-nested-tiny-f32.gguf";
    CHECK(ddtest::run_command(ddtest::tool("dd-parity") + " " + fixture + " --gguf " + da3, &out) == 1);
    CHECK(out == "dd-parity: " + fixture + ": the fixture holds DrivingDepth outputs, but " + da3 +
                 " has no adapter and pixel-scale head; pass the fixture's own model with --gguf, or none\n");
}
