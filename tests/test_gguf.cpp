// GGUF reader/writer: round trips of every value type and dtype, then corrupt files, each of
// which must fail with a dd::Error that says what is wrong (never a crash or an over-read).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "gguf_test_util.h"
#include "tensor/dtype.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

using namespace dd;
using ddtest::TempDir;

namespace {

// Hand-assembled GGUF bytes, for files our writer would refuse to produce.
struct Raw {
    std::vector<uint8_t> b;
    Raw& bytes(const void* p, size_t n) {
        const uint8_t* c = static_cast<const uint8_t*>(p);
        b.insert(b.end(), c, c + n);
        return *this;
    }
    Raw& u8(uint8_t v) { return bytes(&v, 1); }
    Raw& u32(uint32_t v) { return bytes(&v, 4); }
    Raw& u64(uint64_t v) { return bytes(&v, 8); }
    Raw& str(const std::string& s) { return u64(s.size()).bytes(s.data(), s.size()); }
    Raw& tinfo(const std::string& name, const std::vector<uint64_t>& ne, uint32_t type, uint64_t offset) {
        str(name).u32(uint32_t(ne.size()));
        for (uint64_t n : ne) u64(n);
        return u32(type).u64(offset);
    }
    Raw& pad_to(size_t a) {
        while (b.size() % a) b.push_back(0);
        return *this;
    }
    Raw& zeros(size_t n) {
        b.insert(b.end(), n, 0);
        return *this;
    }
};

Raw header(uint64_t n_tensors, uint64_t n_kv, uint32_t version = 3) {
    Raw r;
    return r.bytes("GGUF", 4).u32(version).u64(n_tensors).u64(n_kv);
}

// Opens an exact-size heap copy, so a sanitizer build would catch any read past the end.
void open_bytes(const std::vector<uint8_t>& b) {
    std::vector<uint8_t> copy(b);
    GgufFile::open_memory(copy.data(), copy.size(), "t.gguf");
}
void open_bytes(const Raw& r) { open_bytes(r.b); }

const DType kAllTypes[] = {DType::F32, DType::F16, DType::BF16, DType::Q4_0, DType::Q4_1,
                           DType::Q5_0, DType::Q5_1, DType::Q8_0, DType::I32};

} // namespace

// ---- round trips --------------------------------------------------------------------------

TEST_CASE("gguf: every metadata value type round-trips") {
    TempDir dir;
    const std::string path = dir.file("kv.gguf");
    const std::string with_nul("a\0b", 3);
    {
        GgufWriter w;
        w.set_u8("u8", 255);
        w.set_i8("i8", -128);
        w.set_u16("u16", 65535);
        w.set_i16("i16", -32768);
        w.set_u32("u32", 4294967295u);
        w.set_i32("i32", std::numeric_limits<int32_t>::min());
        w.set_u64("u64", std::numeric_limits<uint64_t>::max());
        w.set_i64("i64", std::numeric_limits<int64_t>::min());
        w.set_f32("f32", 3.25f);
        w.set_f64("f64", -1e300);
        w.set_bool("yes", true);
        w.set_bool("no", false);
        w.set_str("str", "hello, GGUF \xe2\x9c\x93");
        w.set_str("empty", "");
        w.set_str("nul", with_nul);
        w.set_arr_u8("a.u8", {0, 1, 255});
        w.set_arr_i8("a.i8", {-128, 0, 127});
        w.set_arr_u16("a.u16", {1, 65535});
        w.set_arr_i16("a.i16", {-32768, 32767});
        w.set_arr_u32("a.u32", {7, 4294967295u});
        w.set_arr_i32("a.i32", {-1, 0, 2147483647});
        w.set_arr_u64("a.u64", {std::numeric_limits<uint64_t>::max()});
        w.set_arr_i64("a.i64", {std::numeric_limits<int64_t>::min(), 5});
        w.set_arr_f32("a.f32", {0.5f, -2.0f, 1e-7f});
        w.set_arr_f64("a.f64", {0.1, 1e300});
        w.set_arr_bool("a.bool", {true, false, true});
        w.set_arr_str("a.str", {"a", "", "ccc"});
        w.set_arr_i32("a.empty", {});
        w.set_arr_arr_str("a.nested", {{"x", "y"}, {}, {"z"}});
        w.write(path);
    }
    auto f = GgufFile::open(path);
    CHECK(f->version() == 3);
    CHECK(f->alignment() == 32);
    CHECK(f->tensors().empty());
    CHECK(f->kvs().size() == 29);
    CHECK(f->kvs()[0].key == "u8");
    CHECK(f->kvs()[28].key == "a.nested");

    CHECK(f->get_u8("u8") == 255);
    CHECK(f->get_i8("i8") == -128);
    CHECK(f->get_u16("u16") == 65535);
    CHECK(f->get_i16("i16") == -32768);
    CHECK(f->get_u32("u32") == 4294967295u);
    CHECK(f->get_i32("i32") == std::numeric_limits<int32_t>::min());
    CHECK(f->get_u64("u64") == std::numeric_limits<uint64_t>::max());
    CHECK(f->get_i64("i64") == std::numeric_limits<int64_t>::min());
    CHECK(f->get_f32("f32") == 3.25f);
    CHECK(f->get_f64("f64") == -1e300);
    CHECK(f->get_bool("yes") == true);
    CHECK(f->get_bool("no") == false);
    CHECK(f->get_str("str") == "hello, GGUF \xe2\x9c\x93");
    CHECK(f->get_str("empty") == "");
    CHECK(f->get_str("nul") == with_nul);
    CHECK(f->get<std::vector<uint8_t>>("a.u8") == std::vector<uint8_t>{0, 1, 255});
    CHECK(f->get<std::vector<int8_t>>("a.i8") == std::vector<int8_t>{-128, 0, 127});
    CHECK(f->get<std::vector<uint16_t>>("a.u16") == std::vector<uint16_t>{1, 65535});
    CHECK(f->get<std::vector<int16_t>>("a.i16") == std::vector<int16_t>{-32768, 32767});
    CHECK(f->get_arr_u32("a.u32") == std::vector<uint32_t>{7, 4294967295u});
    CHECK(f->get_arr_i32("a.i32") == std::vector<int32_t>{-1, 0, 2147483647});
    CHECK(f->get<std::vector<uint64_t>>("a.u64") == std::vector<uint64_t>{std::numeric_limits<uint64_t>::max()});
    CHECK(f->get_arr_i64("a.i64") == std::vector<int64_t>{std::numeric_limits<int64_t>::min(), 5});
    CHECK(f->get_arr_f32("a.f32") == std::vector<float>{0.5f, -2.0f, 1e-7f});
    CHECK(f->get_arr_f64("a.f64") == std::vector<double>{0.1, 1e300});
    CHECK(f->get_arr_bool("a.bool") == std::vector<bool>{true, false, true});
    CHECK(f->get_arr_str("a.str") == std::vector<std::string>{"a", "", "ccc"});
    CHECK(f->get_arr_i32("a.empty").empty());
    CHECK(f->get_arr_arr_str("a.nested") == std::vector<std::vector<std::string>>{{"x", "y"}, {}, {"z"}});

    SUBCASE("types and counts are visible for a dump tool") {
        const GgufKv* kv = f->find_kv("a.f32");
        REQUIRE(kv);
        CHECK(kv->type == GgufType::ARR);
        CHECK(kv->elem_type == GgufType::F32);
        CHECK(kv->count == 3);
        CHECK(f->find_kv("u16")->type == GgufType::U16);
        CHECK(f->value_to_string(*f->find_kv("i8")) == "-128");
        CHECK(f->value_to_string(*f->find_kv("nul")) == "\"a\\x00b\"");
        CHECK(f->value_to_string(*f->find_kv("a.str")) == "[\"a\", \"\", \"ccc\"]");
        CHECK(f->value_to_string(*f->find_kv("a.nested")) == "[[\"x\", \"y\"], [], [\"z\"]]");
        CHECK(f->value_to_string(*f->find_kv("a.u8"), 2) == "[0, 1, ... (3 items)]");
        CHECK(f->value_to_string(*f->find_kv("yes")) == "true");
    }

    SUBCASE("integers convert when the value fits; floats widen") {
        CHECK(f->get_i64("u8") == 255);
        CHECK(f->get_u32("u16") == 65535);
        CHECK(f->get_i32("i8") == -128);
        CHECK(f->get_f64("f32") == 3.25);
        CHECK(f->get_arr_i64("a.u32") == std::vector<int64_t>{7, 4294967295ll});
        CHECK(f->get_arr_f64("a.f32")[0] == 0.5);
    }

    SUBCASE("defaults apply only to absent keys") {
        CHECK(f->get_u32_or("missing", 7) == 7);
        CHECK(f->get_str_or("missing", "d") == "d");
        CHECK(f->get_arr_f32_or("missing", {1.0f}) == std::vector<float>{1.0f});
        CHECK(f->get_u32_or("u32", 7) == 4294967295u);
        CHECK_FALSE(f->has("missing"));
        CHECK(f->has("u8"));
        CHECK_THROWS_WITH(f->get_u32_or("str", 7), (path + ": metadata key 'str' has type string, expected uint32").c_str());
    }

    SUBCASE("wrong type, missing key and out-of-range values name file and key") {
        CHECK_THROWS_WITH(f->get_u32("missing"), (path + ": metadata key 'missing' is missing").c_str());
        CHECK_THROWS_WITH(f->get_f32("str"), (path + ": metadata key 'str' has type string, expected float32").c_str());
        CHECK_THROWS_WITH(f->get_str("u32"), (path + ": metadata key 'u32' has type uint32, expected string").c_str());
        CHECK_THROWS_WITH(f->get_bool("u8"), (path + ": metadata key 'u8' has type uint8, expected bool").c_str());
        CHECK_THROWS_WITH(f->get_u32("i32"),
                          (path + ": metadata key 'i32' value -2147483648 does not fit in uint32").c_str());
        CHECK_THROWS_WITH(f->get_i8("u8"), (path + ": metadata key 'u8' value 255 does not fit in int8").c_str());
        CHECK_THROWS_WITH(f->get_arr_f32("a.str"),
                          (path + ": metadata key 'a.str' has type array of string, expected array of float32").c_str());
        CHECK_THROWS_WITH(f->get_arr_i32("u8"),
                          (path + ": metadata key 'u8' has type uint8, expected array of int32").c_str());
        CHECK_THROWS_WITH(f->get_u32("a.u32"),
                          (path + ": metadata key 'a.u32' has type array of uint32, expected uint32").c_str());
        CHECK_THROWS_WITH(f->get_arr_arr_str("a.str"),
                          (path + ": metadata key 'a.str' has type array of string, expected array of array of string")
                              .c_str());
    }
}

TEST_CASE("gguf: tensors of every dtype round-trip, aligned, from pointers and producers") {
    TempDir dir;
    const std::string path = dir.file("t.gguf");
    const std::vector<std::vector<int64_t>> shapes = {{64, 3}, {32}, {96, 2, 2}, {32, 1, 2, 3}, {160},
                                                      {32, 5}, {64, 1, 1}, {32, 2}, {5, 7}};
    std::vector<std::vector<uint8_t>> payload;
    {
        GgufWriter w;
        w.set_str("general.architecture", "drivingdepth");
        for (size_t i = 0; i < std::size(kAllTypes); i++) {
            const auto& ne = shapes[i];
            size_t rows = 1;
            for (size_t d = 1; d < ne.size(); d++) rows *= size_t(ne[d]);
            payload.push_back(ddtest::pattern_bytes(dtype_row_bytes(kAllTypes[i], ne[0]) * rows, uint32_t(i)));
            std::string name = std::string("t.") + dtype_name(kAllTypes[i]);
            w.add_tensor(name, kAllTypes[i], int(ne.size()), ne.data(), payload.back().data());
        }
        // Streamed in odd-sized chunks, as a converter would.
        const int64_t ne[2] = {32, 4};
        payload.push_back(ddtest::pattern_bytes(32 * 4 * 4, 99));
        const std::vector<uint8_t>& src = payload.back();
        w.add_tensor("streamed", DType::F32, 2, ne, [&src](const GgufWriter::Emit& emit) {
            for (size_t off = 0; off < src.size(); off += 7) emit(src.data() + off, std::min<size_t>(7, src.size() - off));
        });
        CHECK(w.n_tensors() == 10);
        w.write(path);
    }
    CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
    auto f = GgufFile::open(path);
    REQUIRE(f->tensors().size() == 10);
    CHECK(f->data_offset() % 32 == 0);
    for (size_t i = 0; i < f->tensors().size(); i++) {
        const GgufTensor& t = f->tensors()[i];
        CAPTURE(t.name);
        CHECK(t.offset % 32 == 0);
        CHECK(t.nbytes == payload[i].size());
        CHECK(std::memcmp(t.data, payload[i].data(), t.nbytes) == 0);
        if (i < std::size(kAllTypes)) {
            CHECK(t.name == std::string("t.") + dtype_name(kAllTypes[i]));
            CHECK(t.type == kAllTypes[i]);
            CHECK(t.n_dims == int(shapes[i].size()));
            int64_t n = 1;
            for (int d = 0; d < 4; d++) {
                int64_t want = d < t.n_dims ? shapes[i][d] : 1;
                CHECK(t.ne[d] == want);
                n *= want;
            }
            CHECK(t.n_elements == n);
        }
    }
    const GgufTensor* q = f->find_tensor("t.q5_1");
    REQUIRE(q);
    CHECK(q->type == DType::Q5_1);
    CHECK(q->n_dims == 3);
    CHECK(q->ne[0] == 64);
    CHECK(q->nbytes == 2 * 24);
    CHECK(f->find_tensor("nope") == nullptr);
    CHECK_THROWS_WITH(f->tensor("nope"), (path + ": tensor 'nope' is missing").c_str());
    CHECK(&f->tensor("streamed") == &f->tensors().back());
}

TEST_CASE("gguf: general.alignment sets the data alignment") {
    TempDir dir;
    const std::string path = dir.file("a.gguf");
    std::vector<uint8_t> data(4 * 3, 1);
    GgufWriter w;
    w.set_alignment(64);
    const int64_t ne[1] = {3};
    w.add_tensor("a", DType::F32, 1, ne, data.data());
    w.add_tensor("b", DType::F32, 1, ne, data.data());
    w.write(path);
    auto f = GgufFile::open(path);
    CHECK(f->alignment() == 64);
    CHECK(f->get_u32("general.alignment") == 64);
    CHECK(f->data_offset() % 64 == 0);
    CHECK(f->tensor("b").offset == 64);
}

TEST_CASE("gguf: copy_kv carries entries from one file to another unchanged") {
    TempDir dir;
    GgufWriter a;
    a.set_f32("x", 1.5f);
    a.set_arr_str("names", {"p", "q"});
    a.set_arr_arr_str("nested", {{"r"}, {"s", "t"}});
    a.set_arr_f64("d", {2.0, 3.0});
    a.write(dir.file("a.gguf"));
    auto fa = GgufFile::open(dir.file("a.gguf"));
    GgufWriter b;
    for (const GgufKv& kv : fa->kvs()) b.copy_kv(kv);
    b.write(dir.file("b.gguf"));
    CHECK(ddtest::read_bytes(dir.file("a.gguf")) == ddtest::read_bytes(dir.file("b.gguf")));
}

TEST_CASE("gguf: version 2 files are read") {
    Raw r = header(0, 1, 2).str("k").u32(uint32_t(GgufType::U32)).u32(5);
    auto f = GgufFile::open_memory(r.b.data(), r.b.size(), "v2.gguf");
    CHECK(f->version() == 2);
    CHECK(f->get_u32("k") == 5);
}

// ---- writer refusals ----------------------------------------------------------------------

TEST_CASE("gguf writer: refuses bad names, shapes and keys") {
    GgufWriter w;
    std::vector<uint8_t> data(4096);
    const int64_t ne1[1] = {32};
    const std::string n63(63, 'n'), n64(64, 'n');
    w.add_tensor(n63, DType::F32, 1, ne1, data.data());
    CHECK_THROWS_WITH(w.add_tensor(n64, DType::F32, 1, ne1, data.data()),
                      ("gguf writer: tensor name '" + n64 + "' is 64 bytes long (GGUF allows at most 63)").c_str());
    CHECK_THROWS_WITH(w.add_tensor(n63, DType::F32, 1, ne1, data.data()),
                      ("gguf writer: tensor '" + n63 + "' is added twice").c_str());
    CHECK_THROWS_WITH(w.add_tensor("", DType::F32, 1, ne1, data.data()), "gguf writer: empty tensor name");
    const int64_t ne5[5] = {32, 1, 1, 1, 1};
    CHECK_THROWS_WITH(w.add_tensor("a", DType::F32, 5, ne5, data.data()),
                      "gguf writer: tensor 'a': n_dims = 5 (must be 1 to 4)");
    CHECK_THROWS_WITH(w.add_tensor("a", DType::F32, 0, ne5, data.data()),
                      "gguf writer: tensor 'a': n_dims = 0 (must be 1 to 4)");
    const int64_t ne0[2] = {32, 0};
    CHECK_THROWS_WITH(w.add_tensor("a", DType::F32, 2, ne0, data.data()),
                      "gguf writer: tensor 'a': ne[1] = 0 (must be at least 1)");
    const int64_t ne33[1] = {33};
    CHECK_THROWS_WITH(w.add_tensor("a", DType::Q8_0, 1, ne33, data.data()),
                      "gguf writer: tensor 'a': ne[0] = 33 is not a multiple of the q8_0 block size 32");
    const int64_t huge[2] = {int64_t(1) << 62, 8};
    CHECK_THROWS_WITH(w.add_tensor("a", DType::F32, 2, huge, data.data()),
                      "gguf writer: tensor 'a': element count overflows");
    CHECK_THROWS_WITH(w.add_tensor("a", DType(5), 1, ne1, data.data()), "gguf writer: tensor 'a': unknown type id 5");
    CHECK_THROWS_WITH(w.add_tensor("a", DType::F32, 1, ne1, static_cast<const void*>(nullptr)),
                      "gguf writer: tensor 'a' has no data");

    w.set_u32("k", 1);
    CHECK_THROWS_WITH(w.set_str("k", "again"), "gguf writer: metadata key 'k' is set twice");
    CHECK_THROWS_WITH(w.set_alignment(48), "gguf writer: general.alignment = 48 is not a power of two");
    CHECK_THROWS_WITH(w.set_i32("general.alignment", 32), "gguf writer: general.alignment must be uint32, not int32");
    CHECK(w.n_tensors() == 1);
}

TEST_CASE("gguf writer: a failed write leaves no file behind and keeps the old one") {
    TempDir dir;
    const std::string path = dir.file("m.gguf");
    ddtest::write_bytes(path, {'o', 'l', 'd'});
    const int64_t ne[1] = {32};
    std::vector<uint8_t> src(128, 3);

    SUBCASE("producer gives too few bytes") {
        GgufWriter w;
        w.add_tensor("a", DType::F32, 1, ne, [&](const GgufWriter::Emit& emit) { emit(src.data(), 8); });
        CHECK_THROWS_WITH(w.write(path), (path + ": tensor 'a': producer gave 8 bytes, expected 128").c_str());
    }
    SUBCASE("producer gives too many bytes") {
        GgufWriter w;
        w.add_tensor("a", DType::F32, 1, ne, [&](const GgufWriter::Emit& emit) {
            emit(src.data(), 100);
            emit(src.data(), 100);
        });
        CHECK_THROWS_WITH(w.write(path), (path + ": tensor 'a': producer gave more than its 128 bytes").c_str());
    }
    SUBCASE("producer throws") {
        GgufWriter w;
        w.add_tensor("a", DType::F32, 1, ne, [&](const GgufWriter::Emit&) { fail("source weights unreadable"); });
        CHECK_THROWS_WITH(w.write(path), "source weights unreadable");
    }
    CHECK(ddtest::read_bytes(path) == std::vector<uint8_t>{'o', 'l', 'd'});
    CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST_CASE("gguf writer: an unwritable path is reported") {
    TempDir dir;
    const std::string path = dir.file("no/such/dir/m.gguf");
    GgufWriter w;
    CHECK_THROWS_WITH(w.write(path),
                      (path + ": cannot create " + path + ".tmp: No such file or directory").c_str());
}

// ---- corrupt files ------------------------------------------------------------------------

namespace {

// A small file with every kind of section, and the end of its last tensor's data.
std::vector<uint8_t> small_valid_file(const TempDir& dir, size_t* data_end) {
    GgufWriter w;
    w.set_str("general.architecture", "drivingdepth");
    w.set_u32("dd.depth", 24);
    w.set_arr_f32("dd.mean", {0.485f, 0.456f, 0.406f});
    w.set_arr_str("dd.names", {"a", "bb"});
    w.set_arr_arr_str("dd.groups", {{"x"}, {"y", "z"}});
    w.set_bool("dd.flag", true);
    std::vector<uint8_t> d0(32 * 4, 1), d1(34, 2), d2(40 * 2, 3);
    const int64_t ne0[1] = {32}, ne1[1] = {32}, ne2[2] = {8, 5};
    w.add_tensor("w.f32", DType::F32, 1, ne0, d0.data());
    w.add_tensor("w.q8", DType::Q8_0, 1, ne1, d1.data());
    w.add_tensor("w.f16", DType::F16, 2, ne2, d2.data());
    w.write(dir.file("small.gguf"));
    auto f = GgufFile::open(dir.file("small.gguf"));
    *data_end = 0;
    for (const GgufTensor& t : f->tensors()) *data_end = std::max(*data_end, f->data_offset() + t.offset + t.nbytes);
    return ddtest::read_bytes(dir.file("small.gguf"));
}

} // namespace

TEST_CASE("gguf: a file cut at any byte is rejected with dd::Error") {
    TempDir dir;
    size_t data_end = 0;
    const std::vector<uint8_t> full = small_valid_file(dir, &data_end);
    REQUIRE(data_end <= full.size());
    size_t wrong = 0, first_wrong = 0;
    for (size_t cut = 0; cut < full.size(); cut++) {
        std::vector<uint8_t> part(full.begin(), full.begin() + long(cut));
        bool threw = false;
        try {
            GgufFile::open_memory(part.data(), part.size(), "cut.gguf");
        } catch (const Error&) {
            threw = true;
        }  // any other exception type escapes and fails the test
        // Only the zero padding after the last tensor may be missing.
        bool should_throw = cut < data_end;
        if (threw != should_throw && wrong++ == 0) first_wrong = cut;
    }
    CAPTURE(first_wrong);
    CHECK(wrong == 0);

    SUBCASE("through the mmap path too") {
        for (size_t cut : {size_t(0), size_t(3), size_t(23), size_t(100), data_end - 1}) {
            CAPTURE(cut);
            const std::string p = dir.file("cut.gguf");
            ddtest::write_bytes(p, std::vector<uint8_t>(full.begin(), full.begin() + long(cut)));
            CHECK_THROWS_AS(GgufFile::open(p), Error);
        }
    }
    SUBCASE("messages say where") {
        CHECK_THROWS_WITH(open_bytes(std::vector<uint8_t>()), "t.gguf: truncated: header: magic needs 4 more bytes at offset 0");
        CHECK_THROWS_WITH(open_bytes(std::vector<uint8_t>(full.begin(), full.begin() + 20)),
                          "t.gguf: truncated: header: metadata count needs 4 more bytes at offset 16");
    }
}

TEST_CASE("gguf: bad magic and version") {
    Raw r;
    r.bytes("GGUX", 4).u32(3).u64(0).u64(0);
    CHECK_THROWS_WITH(open_bytes(r), "t.gguf: not a GGUF file: bad magic 'GGUX' (expected 'GGUF')");
    Raw bin;
    bin.u32(0x00ff7f01).u32(3).u64(0).u64(0);
    CHECK_THROWS_WITH(open_bytes(bin), "t.gguf: not a GGUF file: bad magic '\\x01\\x7f\\xff\\x00' (expected 'GGUF')");
    CHECK_THROWS_WITH(open_bytes(header(0, 0, 1)), "t.gguf: unsupported GGUF version 1 (expected 3; 2 is also read)");
    CHECK_THROWS_WITH(open_bytes(header(0, 0, 4)), "t.gguf: unsupported GGUF version 4 (expected 3; 2 is also read)");
    CHECK_THROWS_WITH(open_bytes(header(0, 0, 0x03000000)), "t.gguf: big-endian GGUF files are not supported");
}

TEST_CASE("gguf: absurd counts and lengths") {
    CHECK_THROWS_WITH(open_bytes(header(uint64_t(1) << 40, 0)),
                      "t.gguf: header claims 1099511627776 tensors, impossible in a file of 24 bytes");
    CHECK_THROWS_WITH(open_bytes(header(0, ~uint64_t(0))),
                      "t.gguf: header claims 18446744073709551615 metadata entries, impossible in a file of 24 bytes");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).u64(uint64_t(1) << 63)),
                      "t.gguf: kv 0: key length 9223372036854775808 is larger than the whole file (32 bytes)");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("k").u32(uint32_t(GgufType::STR)).u64(~uint64_t(0))),
                      "t.gguf: kv 0 ('k'): string length 18446744073709551615 is larger than the whole file (45 bytes)");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("a").u32(9).u32(uint32_t(GgufType::F32)).u64(1000)),
                      "t.gguf: kv 0 ('a'): array count 1000 of float32 is impossible in a file of 49 bytes");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("a").u32(9).u32(uint32_t(GgufType::F32)).u64(5).u64(0)),
                      "t.gguf: truncated: kv 0 ('a'): array data needs 12 more bytes at offset 49");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("a").u32(9).u32(uint32_t(GgufType::STR)).u64(1).u64(~uint64_t(0))),
                      "t.gguf: kv 0 ('a'): string length 18446744073709551615 is larger than the whole file (57 bytes)");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("k").u32(uint32_t(GgufType::STR)).u64(10).bytes("abc", 3)),
                      "t.gguf: truncated: kv 0 ('k'): string needs 7 more bytes at offset 45");
}

TEST_CASE("gguf: bad metadata values") {
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("k").u32(13)), "t.gguf: kv 0 ('k'): unknown value type 13");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("k").u32(9).u32(77).u64(0)),
                      "t.gguf: kv 0 ('k'): unknown array element type 77");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("b").u32(uint32_t(GgufType::BOOL)).u8(2)),
                      "t.gguf: kv 0 ('b'): bool value 2 (must be 0 or 1)");
    CHECK_THROWS_WITH(open_bytes(header(0, 2).str("k").u32(4).u32(1).str("k").u32(4).u32(2)),
                      "t.gguf: kv 1: duplicate key 'k' (already used by kv 0)");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("general.alignment").u32(uint32_t(GgufType::I32)).u32(32)),
                      "t.gguf: general.alignment has type int32, expected uint32");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("general.alignment").u32(uint32_t(GgufType::U32)).u32(48)),
                      "t.gguf: general.alignment = 48 is not a power of two");
    CHECK_THROWS_WITH(open_bytes(header(0, 1).str("general.alignment").u32(uint32_t(GgufType::U32)).u32(0)),
                      "t.gguf: general.alignment = 0 is not a power of two");

    // Arrays of arrays: 8 levels are fine, 9 are refused.
    auto nested = [](int levels) {
        Raw r = header(0, 1).str("n").u32(9);
        for (int i = 1; i < levels; i++) r.u32(9).u64(1);
        return r.u32(uint32_t(GgufType::U8)).u64(0);
    };
    CHECK_NOTHROW(open_bytes(nested(8)));
    CHECK_THROWS_WITH(open_bytes(nested(9)), "t.gguf: kv 0 ('n'): arrays nested deeper than 8 levels");
}

TEST_CASE("gguf: bad tensor infos") {
    const uint32_t F32 = 0, Q4_0 = 2;
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {32}, 99, 0)),
                      "t.gguf: tensor info 0 ('w'): unknown tensor type id 99");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {32, 1, 1, 1, 1}, F32, 0)),
                      "t.gguf: tensor info 0 ('w'): n_dims = 5 (must be 1 to 4)");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {}, F32, 0).zeros(8)),
                      "t.gguf: tensor info 0 ('w'): n_dims = 0 (must be 1 to 4)");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {32, 0}, F32, 0)),
                      "t.gguf: tensor info 0 ('w'): ne[1] = 0 (every dimension must be at least 1)");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {uint64_t(1) << 63}, F32, 0)),
                      "t.gguf: tensor info 0 ('w'): ne[0] = -9223372036854775808 (every dimension must be at least 1)");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {uint64_t(1) << 62, uint64_t(1) << 62}, F32, 0)),
                      "t.gguf: tensor info 0 ('w'): element count overflows 64 bits");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {uint64_t(1) << 62}, F32, 0)),
                      "t.gguf: tensor info 0 ('w'): byte size overflows 64 bits");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {33}, Q4_0, 0)),
                      "t.gguf: tensor info 0 ('w'): ne[0] = 33 is not a multiple of the q4_0 block size 32");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo(std::string(64, 'n'), {32}, F32, 0)),
                      "t.gguf: tensor info 0: name is 64 bytes long (at most 63 allowed)");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("", {32}, F32, 0).zeros(8)), "t.gguf: tensor info 0: empty tensor name");
    CHECK_THROWS_WITH(open_bytes(header(1, 0).tinfo("w", {32}, F32, 0).bytes("x", 1)),
                      "t.gguf: truncated or corrupt: tensor 'w' (128 bytes at data offset 0) lies outside the file "
                      "(data section starts at 64, file has 58 bytes)");
}

TEST_CASE("gguf: tensor data misaligned, overlapping, out of range or duplicated") {
    const uint32_t F32 = 0;
    SUBCASE("misaligned") {
        Raw r = header(2, 0).tinfo("a", {4}, F32, 0).tinfo("b", {4}, F32, 16).pad_to(32).zeros(64);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: tensor info 1 ('b'): data offset 16 is not a multiple of the alignment 32");
    }
    SUBCASE("misaligned against a custom alignment") {
        Raw r = header(1, 1).str("general.alignment").u32(uint32_t(GgufType::U32)).u32(64)
                    .tinfo("a", {8}, F32, 32).pad_to(64).zeros(128);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: tensor info 0 ('a'): data offset 32 is not a multiple of the alignment 64");
    }
    SUBCASE("overlapping") {
        Raw r = header(2, 0).tinfo("a", {16}, F32, 0).tinfo("b", {16}, F32, 32).pad_to(32).zeros(96);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: tensors 'a' and 'b' overlap (data offsets [0, 64) and [32, 96))");
    }
    SUBCASE("overlap is found whatever the order in the file") {
        Raw r = header(3, 0).tinfo("c", {8}, F32, 128).tinfo("a", {8}, F32, 0).tinfo("b", {40}, F32, 32)
                    .pad_to(32).zeros(192);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: tensors 'b' and 'c' overlap (data offsets [32, 192) and [128, 160))");
    }
    SUBCASE("out of range") {
        Raw r = header(1, 0).tinfo("a", {16}, F32, ~uint64_t(31)).pad_to(32).zeros(64);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: truncated or corrupt: tensor 'a' (64 bytes at data offset "
                                         "18446744073709551584) lies outside the file (data section starts at 64, "
                                         "file has 128 bytes)");
        Raw s = header(1, 0).tinfo("a", {16}, F32, 32).pad_to(32).zeros(64);
        CHECK_THROWS_AS(open_bytes(s), Error);
    }
    SUBCASE("duplicate tensor names") {
        Raw r = header(2, 0).tinfo("a", {8}, F32, 0).tinfo("a", {8}, F32, 32).pad_to(32).zeros(64);
        CHECK_THROWS_WITH(open_bytes(r), "t.gguf: tensor info 1: duplicate tensor name 'a' (already used by tensor info 0)");
    }
    SUBCASE("adjacent tensors and a missing trailing pad are fine") {
        Raw r = header(2, 0).tinfo("a", {8}, F32, 0).tinfo("b", {4}, F32, 32).pad_to(32).zeros(48);
        auto f = GgufFile::open_memory(r.b.data(), r.b.size(), "ok.gguf");
        CHECK(f->tensor("b").nbytes == 16);
        CHECK(static_cast<const uint8_t*>(f->tensor("b").data) == r.b.data() + 96 + 32);
    }
}

TEST_CASE("gguf: files that cannot be opened") {
    TempDir dir;
    const std::string missing = dir.file("missing.gguf");
    CHECK_THROWS_WITH(GgufFile::open(missing), (missing + ": cannot open: No such file or directory").c_str());
    const std::string sub = dir.file("sub");
    std::filesystem::create_directories(sub);
    CHECK_THROWS_WITH(GgufFile::open(sub), (sub + ": not a regular file").c_str());
    const std::string empty = dir.file("empty.gguf");
    ddtest::write_bytes(empty, {});
    CHECK_THROWS_WITH(GgufFile::open(empty), (empty + ": truncated: header: magic needs 4 more bytes at offset 0").c_str());
    CHECK_THROWS_WITH(GgufFile::open_memory(nullptr, 100, "null.gguf"),
                      "null.gguf: truncated: header: magic needs 4 more bytes at offset 0");
}
