// The strict safetensors reader: the fixtures open, every dtype converts, and each kind of
// broken file fails at open with a message naming the file, the tensor and the fault.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "gguf_test_util.h"
#include "safetensors_test_util.h"
#include "tensor/error.h"
#include "tensor/quant.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;
using namespace ddtest;

namespace {

std::unique_ptr<SafetensorsFile> open_bytes(const std::vector<uint8_t>& b) {
    return SafetensorsFile::open_memory(b.data(), b.size(), "x.safetensors");
}

// Header with two 4-element F32 tensors a, b at the given offsets over `data_bytes` of data.
std::vector<uint8_t> two_tensors(const std::string& a, const std::string& b, size_t data_bytes) {
    return raw_safetensors("{\"a\":" + a + ",\"b\":" + b + "}", std::vector<uint8_t>(data_bytes, 0));
}

const char* kA = "{\"dtype\":\"F32\",\"shape\":[4],\"data_offsets\":[0,16]}";

} // namespace

TEST_CASE("safetensors: the drivingdepth-tiny checkpoint opens with every tensor in file order") {
    auto f = SafetensorsFile::open(data_dir() + "/drivingdepth-tiny/model.safetensors");
    CHECK(f->tensors().size() == 594);
    std::vector<std::string> names = f->names();
    REQUIRE(names.size() == 594);
    CHECK(names[0] == "da3.backbone.pretrained.cls_token");
    CHECK(names[1] == "da3.backbone.pretrained.camera_token");
    CHECK(names[7] == "da3.backbone.pretrained.blocks.0.attn.qkv.weight");
    CHECK(f->metadata().at("format") == "pt");

    const SafetensorsTensor& qkv = f->get("da3.backbone.pretrained.blocks.0.attn.qkv.weight");
    CHECK(qkv.dtype == StDType::F32);
    CHECK(qkv.shape == std::vector<int64_t>{72, 24});
    CHECK(qkv.nbytes == 72 * 24 * 4);
    CHECK(qkv.shape_str() == "(72, 24)");
    std::vector<float> v = f->to_floats(qkv.name);
    float first;
    std::memcpy(&first, qkv.data, 4);
    CHECK(v.size() == 72 * 24);
    CHECK(v[0] == first);

    const SafetensorsTensor& alpha = f->get("da3.pix_scale_head.scratch.scale_coff");
    CHECK(alpha.shape.empty());
    CHECK(alpha.numel() == 1);
    CHECK(alpha.shape_str() == "()");
    CHECK(f->to_floats(alpha.name)[0] == doctest::Approx(0.8705434799194336));
    CHECK(f->find("no.such.tensor") == nullptr);
    CHECK_THROWS_WITH(f->get("no.such.tensor"),
                      (data_dir() + "/drivingdepth-tiny/model.safetensors: tensor 'no.such.tensor' is not in the file")
                          .c_str());
}

TEST_CASE("safetensors: fixture outputs in U8 and I64 convert to float") {
    auto f = SafetensorsFile::open(data_dir() + "/drivingdepth-tiny/expected.safetensors");
    const SafetensorsTensor& kv = f->get("adapter.kv_indices");
    CHECK(kv.dtype == StDType::I64);
    CHECK(kv.shape == std::vector<int64_t>{12, 4});
    std::vector<float> idx = f->to_floats("adapter.kv_indices");
    for (float x : idx) {
        CHECK(x >= 0);
        CHECK(x < 12);
        CHECK(x == std::floor(x));
    }
    const SafetensorsTensor& sky = f->get("output.sky_mask");
    CHECK(sky.dtype == StDType::U8);
    std::vector<float> m = f->to_floats("output.sky_mask");
    size_t ones = 0;
    for (size_t i = 0; i < m.size(); i++) {
        CHECK((m[i] == 0.0f || m[i] == 1.0f));
        ones += m[i] == 1.0f;
        if (m[i] != float(sky.data[i])) FAIL("U8 value " << i << " differs");
    }
    CHECK(ones > 0);
    CHECK(f->get("nested.sky_max_depth").shape.empty());
}

TEST_CASE("safetensors: every dtype converts exactly") {
    auto u16 = [](std::vector<uint16_t> v) {
        std::vector<uint8_t> b(v.size() * 2);
        std::memcpy(b.data(), v.data(), b.size());
        return b;
    };
    std::vector<uint8_t> i64(16), f64(16), i32(8);
    int64_t iv[2] = {-7, 1 << 20};
    double dv[2] = {0.25, -3.5};
    int32_t jv[2] = {-1, 42};
    std::memcpy(i64.data(), iv, 16);
    std::memcpy(f64.data(), dv, 16);
    std::memcpy(i32.data(), jv, 8);
    std::vector<uint8_t> file = build_safetensors({
        {"h", "F16", {3}, u16({fp32_to_fp16(1.0f), fp32_to_fp16(-2.5f), fp32_to_fp16(0.5f)})},
        {"b", "BF16", {2}, u16({fp32_to_bf16(3.0f), fp32_to_bf16(-0.125f)})},
        {"i", "I64", {2}, i64},
        {"d", "F64", {2}, f64},
        {"j", "I32", {2}, i32},
        {"u", "U8", {3}, {0, 1, 255}},
        {"t", "BOOL", {2}, {0, 1}},
        {"e", "F32", {0, 3}, {}},
    });
    auto f = open_bytes(file);
    CHECK(f->to_floats("h") == std::vector<float>{1.0f, -2.5f, 0.5f});
    CHECK(f->to_floats("b") == std::vector<float>{3.0f, -0.125f});
    CHECK(f->to_floats("i") == std::vector<float>{-7.0f, 1048576.0f});
    CHECK(f->to_floats("d") == std::vector<float>{0.25f, -3.5f});
    CHECK(f->to_floats("j") == std::vector<float>{-1.0f, 42.0f});
    CHECK(f->to_floats("u") == std::vector<float>{0.0f, 1.0f, 255.0f});
    CHECK(f->to_floats("t") == std::vector<float>{0.0f, 1.0f});
    CHECK(f->to_floats("e").empty());
    float part[2];
    SafetensorsFile::read_floats(f->get("h"), 1, 2, part);
    CHECK(part[0] == -2.5f);
    CHECK(part[1] == 0.5f);
}

TEST_CASE("safetensors: broken files fail with the file, the tensor and the fault") {
    CHECK_THROWS_WITH(open_bytes({1, 2, 3, 4, 5}),
                      "x.safetensors: not a safetensors file: 5 bytes, too short for the 8-byte header length");
    {
        std::vector<uint8_t> b = raw_safetensors("{}", std::vector<uint8_t>(18, 0));
        uint64_t n = 1000;
        std::memcpy(b.data(), &n, 8);
        CHECK_THROWS_WITH(open_bytes(b), "x.safetensors: truncated: the header needs 1000 bytes but only 20 follow the "
                                         "length field");
        n = uint64_t(1) << 40;
        std::memcpy(b.data(), &n, 8);
        CHECK_THROWS_WITH(open_bytes(b), "x.safetensors: not a safetensors file: header length 1099511627776 is over "
                                         "the 100 MB limit");
    }
    SUBCASE("truncated data") {
        std::vector<uint8_t> b = build_safetensors({{"a", "F32", {4}, f32_bytes({1, 2, 3, 4})},
                                                    {"b", "F32", {4}, f32_bytes({5, 6, 7, 8})}});
        b.resize(b.size() - 4);
        CHECK_THROWS_WITH(open_bytes(b), "x.safetensors: tensor 'b': data_offsets [16, 32) run past the end of the "
                                         "28-byte data section (file truncated?)");
    }
    SUBCASE("dtype inconsistent with the byte span") {
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F16\",\"shape\":[4],\"data_offsets\":[0,16]}}",
                                       std::vector<uint8_t>(16, 0))),
            "x.safetensors: tensor 'a': dtype F16 and shape (4,) need 8 bytes but data_offsets [0, 16) hold 16");
    }
    SUBCASE("shape inconsistent with the byte span") {
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"w\":{\"dtype\":\"F32\",\"shape\":[3,2],\"data_offsets\":[0,16]}}",
                                       std::vector<uint8_t>(16, 0))),
            "x.safetensors: tensor 'w': dtype F32 and shape (3, 2) need 24 bytes but data_offsets [0, 16) hold 16");
    }
    SUBCASE("overlapping tensors") {
        CHECK_THROWS_WITH(open_bytes(two_tensors(kA, "{\"dtype\":\"F32\",\"shape\":[4],\"data_offsets\":[8,24]}", 24)),
                          "x.safetensors: tensors 'a' and 'b' overlap (data_offsets [0, 16) and [8, 24))");
    }
    SUBCASE("a gap between tensors") {
        CHECK_THROWS_WITH(
            open_bytes(two_tensors(kA, "{\"dtype\":\"F32\",\"shape\":[4],\"data_offsets\":[20,36]}", 36)),
            "x.safetensors: bytes [16, 20) of the data section before tensor 'b' belong to no tensor");
    }
    SUBCASE("trailing bytes") {
        CHECK_THROWS_WITH(open_bytes(raw_safetensors(std::string("{\"a\":") + kA + "}", std::vector<uint8_t>(20, 0))),
                          "x.safetensors: the last 4 bytes of the data section belong to no tensor");
    }
    SUBCASE("offsets out of range") {
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F32\",\"shape\":[4],\"data_offsets\":[100,116]}}",
                                       std::vector<uint8_t>(16, 0))),
            "x.safetensors: tensor 'a': data_offsets [100, 116) run past the end of the 16-byte data section (file "
            "truncated?)");
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F32\",\"shape\":[0],\"data_offsets\":[16,0]}}",
                                       std::vector<uint8_t>(16, 0))),
            "x.safetensors: tensor 'a': data_offsets [16, 0) end before they begin");
    }
    SUBCASE("header faults") {
        CHECK_THROWS_WITH(open_bytes(raw_safetensors("[1,2]", {})),
                          "x.safetensors: the header is array, expected a JSON object");
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F8_E4M3\",\"shape\":[4],\"data_offsets\":[0,4]}}",
                                       std::vector<uint8_t>(4, 0))),
            "x.safetensors: tensor 'a': unsupported dtype 'F8_E4M3'");
        CHECK_THROWS_WITH(open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F32\",\"shape\":[4]}}", {})),
                          "x.safetensors: tensor 'a': 'data_offsets' is missing");
        CHECK_THROWS_WITH(
            open_bytes(raw_safetensors("{\"a\":{\"dtype\":\"F32\",\"shape\":[-4],\"data_offsets\":[0,16]}}",
                                       std::vector<uint8_t>(16, 0))),
            "x.safetensors: tensor 'a': shape contains -4, expected a non-negative integer");
        CHECK_THROWS_WITH(open_bytes(raw_safetensors(std::string("{\"a\":") + kA + ",\"a\":" + kA + "}",
                                                     std::vector<uint8_t>(16, 0))),
                          "x.safetensors: tensor 'a' appears twice in the header");
        CHECK_THROWS_WITH(open_bytes(raw_safetensors("{\"__metadata__\":{\"n\":3}}", {})),
                          "x.safetensors: __metadata__ entry 'n' is number, expected a string");
        try {
            open_bytes(raw_safetensors("{\"a\": nope}", {}));
            FAIL("bad JSON accepted");
        } catch (const Error& e) {
            CHECK(std::string(e.what()).rfind("x.safetensors: the 11-byte header is not valid JSON: ", 0) == 0);
        }
    }
}

TEST_CASE("safetensors: a file on disk is mapped; a missing one names the path") {
    TempDir dir;
    const std::string p = dir.file("m.safetensors");
    write_bytes(p, build_safetensors({{"w", "F32", {2, 2}, f32_bytes({1, 2, 3, 4})}}));
    auto f = SafetensorsFile::open(p);
    CHECK(f->path() == p);
    CHECK(f->to_floats("w") == std::vector<float>{1, 2, 3, 4});
    CHECK_THROWS_WITH(SafetensorsFile::open(dir.file("none.safetensors")),
                      (dir.file("none.safetensors") + ": cannot open: No such file or directory").c_str());
}
