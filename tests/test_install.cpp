// Packaging: `cmake --install` into a temp prefix, then an external C project finds the library
// through pkg-config and through find_package(ddcore), links, and runs; and the c-embed example
// runs on real image files.
#include <doctest/doctest.h>

#include "test_util.h"

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "pipeline/image_write.h"

namespace {


const char* kApp = R"(#include <stdio.h>
#include <string.h>
#include "dd.h"
int main(int argc, char **argv) {
    dd_model *m = NULL;
    dd_model_params p = dd_model_default_params();
    dd_model_info info;
    if (argc < 2 || dd_model_load(argv[1], &p, &m) != DD_OK) { printf("load failed: %s\n", dd_last_error()); return 1; }
    memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    if (dd_model_get_info(m, &info) != DD_OK) return 1;
    printf("ddcore %s: %dx%d adapter=%d\n", dd_version(), info.input_width, info.input_height, info.has_adapter);
    dd_model_free(m);
    return 0;
}
)";

} // namespace

TEST_CASE("an external C project finds the installed library with pkg-config and with CMake") {
    const ddtest::TempDir scratch("dd-install-test");
    REQUIRE(!scratch.path.empty());
    const std::string tmp = scratch.path, prefix = tmp + "/prefix", model = ddtest::build_dir() + "/gguf/drivingdepth-tiny-f32.gguf";
    std::string out;
    REQUIRE_MESSAGE(ddtest::run_command("cmake --install " + ddtest::build_dir() + " --prefix " + prefix, &out) == 0, out);
    std::ofstream(tmp + "/app.c") << kApp;

    // pkg-config
    const std::string env = "PKG_CONFIG_PATH=" + prefix + "/lib/pkgconfig";
    int rc = ddtest::run_command("cd " + tmp + " && cc -std=c99 -pedantic -Wall -Werror app.c $(" + env +
                    " pkg-config --cflags --libs ddcore) -o app_pc && LD_LIBRARY_PATH=" + prefix + "/lib ./app_pc " + model,
                &out);
    INFO(out);
    CHECK(rc == 0);
    CHECK(out.find("70x42 adapter=1") != std::string::npos);

    // find_package(ddcore)
    std::ofstream(tmp + "/CMakeLists.txt") << "cmake_minimum_required(VERSION 3.18)\nproject(app C)\n"
                                              "find_package(ddcore 0.1 REQUIRED)\nadd_executable(app app.c)\n"
                                              "target_link_libraries(app PRIVATE ddcore::ddcore)\n";
    rc = ddtest::run_command("cmake -S " + tmp + " -B " + tmp + "/build -DCMAKE_PREFIX_PATH=" + prefix + " >/dev/null && cmake --build " + tmp +
                "/build >/dev/null && " + tmp + "/build/app " + model,
            &out);
    INFO(out);
    CHECK(rc == 0);
    CHECK(out.find("70x42 adapter=1") != std::string::npos);
}

TEST_CASE("c-embed runs on image files and writes one depth map per view") {
    const ddtest::TempDir scratch("dd-install-test");
    REQUIRE(!scratch.path.empty());
    const std::string tmp = scratch.path, model = ddtest::build_dir() + "/gguf/drivingdepth-tiny-f32.gguf";
    std::vector<std::string> images;
    for (int v = 0; v < 6; ++v) {
        std::vector<uint8_t> rgb(size_t(96 * 64 * 3));
        for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t((i * 31 + size_t(v) * 17) % 255);
        images.push_back(tmp + "/cam" + std::to_string(v) + ".png");
        dd::write_png_rgb8(images.back(), rgb.data(), 96, 64);
    }
    std::string cmd = ddtest::build_dir() + "/bin/c-embed " + model + " " + tmp + "/depth_";
    for (const auto& p : images) cmd += " " + p;
    std::string out;
    const int rc = ddtest::run_command(cmd, &out);
    INFO(out);
    REQUIRE(rc == 0);
    for (int v = 0; v < 6; ++v) {
        std::ifstream f(tmp + "/depth_" + std::to_string(v) + ".f32", std::ios::binary);
        std::vector<float> d(70 * 42);
        f.read(reinterpret_cast<char*>(d.data()), long(d.size() * sizeof(float)));
        CHECK(f.gcount() == long(d.size() * sizeof(float)));
        for (float x : d) CHECK_MESSAGE((std::isfinite(x) && x > 0), "view " << v);
    }
    CHECK(ddtest::run_command(ddtest::build_dir() + "/bin/c-embed " + model + " " + tmp + "/x " + tmp + "/missing.png", &out) == 2);
    CHECK(out.find("missing.png") != std::string::npos);
}
