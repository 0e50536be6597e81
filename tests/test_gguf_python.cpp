// Interoperability with the reference Python `gguf` package (what llama.cpp's tools use): files we
// write must open in gguf.GGUFReader with the same tensors and metadata, and files its
// GGUFWriter produces must open in ours. Skipped, with a message, where python3 or gguf is absent.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "gguf_test_util.h"
#include "tensor/dtype.h"
#include "tensor/gguf.h"

using namespace dd;

namespace {

std::string shell_quote(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

std::string check_script() {
    if (std::filesystem::exists("tests/gguf_check.py")) return "tests/gguf_check.py";  // cwd = repo root
    return (std::filesystem::path(__FILE__).parent_path() / "gguf_check.py").string();
}

// Runs a shell command; returns its exit status, with its output in *out.
int run(const std::string& cmd, std::string* out) {
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return -1;
    char buf[4096];
    size_t n;
    out->clear();
    while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out->append(buf, n);
    int st = pclose(p);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

bool python_gguf_available(std::string* why) {
    std::string out;
    if (run("python3 -c 'import sys'", &out) != 0) {
        *why = "python3 not found";
        return false;
    }
    if (run("python3 -c 'import gguf, numpy'", &out) != 0) {
        *why = "the python gguf package is not installed (pip install gguf)";
        return false;
    }
    return true;
}

std::string hex64(uint64_t h) {
    char buf[17];
    std::snprintf(buf, sizeof(buf), "%016llx", (unsigned long long)h);
    return buf;
}

} // namespace

TEST_CASE("gguf: our files open in the Python gguf package") {
    std::string why;
    if (!python_gguf_available(&why)) {
        MESSAGE("skipped: " << why);
        return;
    }
    ddtest::TempDir dir;
    const std::string path = dir.file("py.gguf");
    const DType types[] = {DType::F32, DType::F16, DType::BF16, DType::Q4_0, DType::Q4_1,
                           DType::Q5_0, DType::Q5_1, DType::Q8_0, DType::I32};
    std::vector<std::vector<uint8_t>> data;
    std::string tensors_json;
    {
        GgufWriter w;
        w.set_str("general.architecture", "drivingdepth");
        w.set_u32("dd.vit.depth", 40);
        w.set_i64("dd.i64", -5);
        w.set_f32("dd.eps", 1e-6f);
        w.set_f64("dd.f64", 0.125);
        w.set_bool("dd.flag", true);
        w.set_u8("dd.u8", 200);
        w.set_arr_f32("dd.mean", {0.485f, 0.456f, 0.406f});
        w.set_arr_i32("dd.layers", {4, 11, 17, 23});
        w.set_arr_str("dd.names", {"anyview", "metric"});
        w.set_arr_arr_str("dd.nested", {{"x", "y"}, {"z"}});
        for (size_t i = 0; i < std::size(types); i++) {
            const int64_t ne[3] = {64, int64_t(i) + 1, 2};
            size_t nbytes = dtype_row_bytes(types[i], ne[0]) * size_t(ne[1] * ne[2]);
            data.push_back(ddtest::pattern_bytes(nbytes, uint32_t(i) + 7));
            std::string name = std::string("blk.") + std::to_string(i) + "." + dtype_name(types[i]);
            w.add_tensor(name, types[i], 3, ne, data.back().data());
            tensors_json += std::string(i ? "," : "") + "{\"name\":\"" + name + "\",\"type\":" +
                            std::to_string(unsigned(types[i])) + ",\"ne\":[64," + std::to_string(i + 1) +
                            ",2],\"n_bytes\":" + std::to_string(nbytes) + ",\"fnv1a\":\"" +
                            hex64(ddtest::fnv1a(data.back().data(), nbytes)) + "\"}";
        }
        w.write(path);
    }
    auto f = GgufFile::open(path);
    const std::string expect = dir.file("expect.json");
    {
        std::ofstream e(expect);
        e << "{\"alignment\":32,\"data_offset\":" << f->data_offset() << ",\"tensors\":[" << tensors_json
          << "],\"kv\":{"
          << "\"general.architecture\":{\"type\":8,\"value\":\"drivingdepth\"},"
          << "\"dd.vit.depth\":{\"type\":4,\"value\":40},"
          << "\"dd.i64\":{\"type\":11,\"value\":-5},"
          << "\"dd.eps\":{\"type\":6,\"value\":1e-6},"
          << "\"dd.f64\":{\"type\":12,\"value\":0.125},"
          << "\"dd.flag\":{\"type\":7,\"value\":true},"
          << "\"dd.u8\":{\"type\":0,\"value\":200},"
          << "\"dd.mean\":{\"type\":9,\"elem_type\":6,\"value\":[0.485,0.456,0.406]},"
          << "\"dd.layers\":{\"type\":9,\"elem_type\":5,\"value\":[4,11,17,23]},"
          << "\"dd.names\":{\"type\":9,\"elem_type\":8,\"value\":[\"anyview\",\"metric\"]},"
          << "\"dd.nested\":{\"type\":9,\"elem_type\":9,\"value\":[\"x\",\"y\",\"z\"]}"
          << "}}";
    }
    std::string out;
    int rc = run("python3 " + shell_quote(check_script()) + " " + shell_quote(path) + " " + shell_quote(expect), &out);
    INFO(out);
    CHECK(rc == 0);
}

TEST_CASE("gguf: files from the Python gguf package open here") {
    std::string why;
    if (!python_gguf_available(&why)) {
        MESSAGE("skipped: " << why);
        return;
    }
    ddtest::TempDir dir;
    const std::string path = dir.file("from_py.gguf");
    std::string out;
    int rc = run("python3 " + shell_quote(check_script()) + " --write " + shell_quote(path), &out);
    INFO(out);
    REQUIRE(rc == 0);

    auto f = GgufFile::open(path);
    CHECK(f->get_str("general.architecture") == "pytest");
    CHECK(f->get_u32("py.u32") == 7);
    CHECK(f->get_f32("py.f32") == 0.25f);
    CHECK(f->get_str("py.str") == "hi");
    CHECK(f->get_bool("py.bool"));
    CHECK(f->get_arr_i32("py.ints") == std::vector<int32_t>{1, 2, 3});
    CHECK(f->get_arr_str("py.strs") == std::vector<std::string>{"a", "bc"});
    REQUIRE(f->tensors().size() == 3);

    const GgufTensor& a = f->tensor("py.f32");
    CHECK(a.type == DType::F32);
    CHECK(a.n_dims == 2);
    CHECK(a.ne[0] == 4);
    CHECK(a.ne[1] == 3);
    const float* v = static_cast<const float*>(a.data);
    for (int i = 0; i < 12; i++) CHECK(v[i] == float(i));

    const GgufTensor& h = f->tensor("py.f16");
    CHECK(h.type == DType::F16);
    CHECK(h.ne[0] == 8);
    CHECK(h.ne[1] == 2);
    CHECK(static_cast<const uint16_t*>(h.data)[0] == 0x3c00);  // 1.0 in half precision

    const GgufTensor& q = f->tensor("py.q8");
    CHECK(q.type == DType::Q8_0);
    CHECK(q.ne[0] == 32);
    CHECK(q.ne[1] == 2);
    CHECK(q.nbytes == 68);
    CHECK(static_cast<const uint8_t*>(q.data)[67] == 67);
}
