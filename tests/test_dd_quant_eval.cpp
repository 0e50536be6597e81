// dd-quant-eval end to end on the tiny model and the tiny clip: the table, CSV and plot it
// writes, F32-vs-F32 error exactly 0, a q8_0 error that is there but small, bits per weight,
// recipes, --sensitivity with a proposal, temporary files cleaned up, and bad input.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.h"
#include "tiny_clip_util.h"

namespace {

std::string bin(const char* tool) {
    const char* d = std::getenv("DD_BIN_DIR");
    return std::string(d ? d : "build/bin") + "/" + tool;
}

std::string tiny_model() {
    const char* d = std::getenv("DD_BUILD_DIR");
    return std::string(d ? d : "build") + "/gguf/drivingdepth-tiny-f32.gguf";
}

// Runs cmd; stdout into *out, stderr into *err.
int run(const std::string& cmd, const std::string& dir, std::string* out, std::string* err) {
    const std::string err_path = dir + "/stderr.txt";
    FILE* p = popen((cmd + " 2>" + err_path).c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    out->clear();
    while (size_t n = fread(buf, 1, sizeof buf, p)) out->append(buf, n);
    const int st = pclose(p);
    std::ifstream e(err_path);
    *err = std::string((std::istreambuf_iterator<char>(e)), {});
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

struct Scratch {
    std::string path;
    Scratch() {
        char tmpl[] = "/tmp/dd-quant-eval-test-XXXXXX";
        REQUIRE(mkdtemp(tmpl) != nullptr);
        path = tmpl;
    }
    ~Scratch() {
        // DD_TEST_KEEP_TMP keeps the directory (and the tiny clip in it, for running the tool by hand).
        if (std::getenv("DD_TEST_KEEP_TMP")) return;
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
};

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> v;
    std::string item;
    std::istringstream ss(s);
    while (std::getline(ss, item, sep)) v.push_back(item);
    if (!s.empty() && s.back() == sep) v.push_back("");
    return v;
}

std::vector<std::string> lines_of(const std::string& text) { return split(text, '\n'); }

// CSV rows keyed by variant, each a map column -> field.
using CsvRow = std::map<std::string, std::string>;
std::map<std::string, CsvRow> read_csv(const std::string& path, std::string* header) {
    std::ifstream f(path);
    REQUIRE(f.good());
    std::getline(f, *header);
    const std::vector<std::string> cols = split(*header, ',');
    std::map<std::string, CsvRow> rows;
    std::string line;
    while (std::getline(f, line)) {
        const std::vector<std::string> fields = split(line, ',');
        REQUIRE(fields.size() == cols.size());
        CsvRow r;
        for (size_t i = 0; i < cols.size(); ++i) r[cols[i]] = fields[i];
        rows[r["variant"]] = r;
    }
    return rows;
}

double num(const CsvRow& r, const std::string& col) {
    const std::string& v = r.at(col);
    REQUIRE_MESSAGE(!v.empty(), col);
    return std::stod(v);
}

bool dir_is_empty(const std::string& dir) { return std::filesystem::is_empty(dir); }

const char* const kHeader =
    "kind,variant,bpw,bpw_quantized,params,quantized_params,file_bytes,weight_bytes,activation_peak_bytes,"
    "peak_bytes,seconds,absrel,delta1,max_abs_dspix,mean_abs_dspix,edge_cr,delta_edge_cr,sky_changed_pct,scale_change_pct,absrel_same_scale";

} // namespace

TEST_CASE("dd-quant-eval --types f32,q8_0 on the tiny model: table, CSV, plot, exact zero for f32") {
    Scratch dir;
    ddtest::write_tiny_clip(dir.path);
    const std::string tmp = dir.path + "/tmp";
    REQUIRE(mkdir(tmp.c_str(), 0755) == 0);
    std::string out, err;
    const int rc = run("TMPDIR=" + tmp + " " + bin("dd-quant-eval") + " " + tiny_model() + " " + dir.path +
                           "/clip.json --types f32,q8_0 --threads 2 --csv " + dir.path + "/r.csv --plot " +
                           dir.path + "/r.png",
                       dir.path, &out, &err);
    INFO(out);
    INFO(err);
    REQUIRE(rc == 0);
    CHECK(dir_is_empty(tmp));  // every temporary GGUF removed

    // The table: one header with every column, then the reference and one row per type.
    const std::vector<std::string> lines = lines_of(out);
    size_t h = 0;
    while (h < lines.size() && lines[h].rfind("variant", 0) != 0) ++h;
    REQUIRE(h < lines.size());
    size_t at = 0;
    for (const char* col : {"variant", "kind", "bpw", "bpw(q)", "file", "peak mem", "time s", "AbsRel", "delta1%",
                            "max|dS|", "mean|dS|", "EdgeCR", "dEdgeCR", "sky chg%", "d s_g %", "AbsRel@s"}) {
        const size_t p = lines[h].find(col, at);
        CHECK_MESSAGE(p != std::string::npos, col);
        if (p != std::string::npos) at = p + 1;
    }
    REQUIRE(h + 3 < lines.size());
    CHECK(lines[h + 1].rfind("reference ", 0) == 0);
    CHECK(lines[h + 2].rfind("f32 ", 0) == 0);
    CHECK(lines[h + 3].rfind("q8_0 ", 0) == 0);
    std::istringstream f32_cols(lines[h + 2]);
    std::vector<std::string> f32_fields{std::istream_iterator<std::string>(f32_cols), {}};
    REQUIRE(f32_fields.size() == 18);  // "peak mem" and "file" values are "8.57 MB": two words each
    CHECK(f32_fields[9] == "0");        // AbsRel
    CHECK(f32_fields[10] == "100.000"); // delta1

    // The CSV.
    std::string header;
    const auto rows = read_csv(dir.path + "/r.csv", &header);
    CHECK(header == kHeader);
    REQUIRE(rows.size() == 3);
    const CsvRow& ref = rows.at("reference");
    const CsvRow& f32 = rows.at("f32");
    const CsvRow& q8 = rows.at("q8_0");
    CHECK(ref.at("kind") == "reference");
    CHECK(ref.at("absrel").empty());
    CHECK(f32.at("kind") == "type");
    CHECK(num(f32, "bpw") == 32.0);
    CHECK(f32.at("bpw_quantized").empty());
    CHECK(num(f32, "weight_bytes") == num(ref, "weight_bytes"));
    // The f32 variant is a byte copy of the model: its outputs must be identical, not close.
    CHECK(num(f32, "absrel") == 0.0);
    CHECK(num(f32, "delta1") == 100.0);
    CHECK(num(f32, "max_abs_dspix") == 0.0);
    CHECK(num(f32, "mean_abs_dspix") == 0.0);
    CHECK(num(f32, "delta_edge_cr") == 0.0);
    CHECK(num(f32, "sky_changed_pct") == 0.0);
    CHECK(num(f32, "scale_change_pct") == 0.0);
    CHECK(num(f32, "absrel_same_scale") == 0.0);
    // q8_0: a real but small error; its quantized tensors cost exactly 34 bytes per 32 weights.
    CHECK(num(q8, "absrel") > 0.0);
    CHECK(num(q8, "absrel") < 0.05);
    CHECK(num(q8, "delta1") > 99.0);
    CHECK(num(q8, "max_abs_dspix") > 0.0);
    CHECK(num(q8, "bpw_quantized") == doctest::Approx(8.5).epsilon(1e-9));
    CHECK(num(q8, "quantized_params") > 0);
    CHECK(num(q8, "bpw") < 32.0);
    CHECK(num(q8, "file_bytes") < num(f32, "file_bytes"));
    CHECK(num(q8, "peak_bytes") == num(q8, "weight_bytes") + num(q8, "activation_peak_bytes"));
    CHECK(num(q8, "activation_peak_bytes") > 0);
    CHECK(num(q8, "seconds") > 0);

    // The plot: a PNG of the documented size.
    std::ifstream png(dir.path + "/r.png", std::ios::binary);
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(png)), {});
    REQUIRE(bytes.size() > 33);
    CHECK(std::string(bytes.begin() + 1, bytes.begin() + 4) == "PNG");
    auto be32 = [&](size_t i) { return bytes[i] << 24 | bytes[i + 1] << 16 | bytes[i + 2] << 8 | bytes[i + 3]; };
    CHECK(be32(16) == 900);
    CHECK(be32(20) == 560);
}

TEST_CASE("dd-quant-eval --recipe and --sensitivity with a budget on the tiny model") {
    Scratch dir;
    ddtest::write_tiny_clip(dir.path);
    std::ofstream(dir.path + "/mlp.txt") << "# the any-view MLPs in q8_0, the rest f32\nanyview.blk.*.mlp.*  q8_0\n";
    std::string out, err;
    // 4.52 MB lies between everything in q4_0 (4.50 MB) and everything in f16 (4.54 MB).
    const int rc = run(bin("dd-quant-eval") + " " + tiny_model() + " " + dir.path + "/clip.json --types q4_0 --recipe " +
                           dir.path + "/mlp.txt --sensitivity --budget-gb 0.00452 --recipe-out " + dir.path +
                           "/proposed.txt --csv " + dir.path + "/r.csv --threads 2 --quiet",
                       dir.path, &out, &err);
    INFO(out);
    INFO(err);
    REQUIRE(rc == 0);
    CHECK(err.empty());  // --quiet

    std::string header;
    const auto rows = read_csv(dir.path + "/r.csv", &header);
    const CsvRow& mlp = rows.at("recipe:mlp.txt");
    CHECK(mlp.at("kind") == "recipe");
    CHECK(num(mlp, "bpw_quantized") == doctest::Approx(8.5).epsilon(1e-9));
    CHECK(num(mlp, "quantized_params") > 0);
    CHECK(num(mlp, "absrel") > 0);

    // One row per group; the ranking lists them by added error, most harmful first.
    int groups = 0;
    for (const auto& kv : rows) groups += kv.second.at("kind") == "group";
    CHECK(groups == 26);  // 10 blocks x (attention, MLP), 3 heads, adapter, camera encoder, metric ViT
    CHECK(rows.count("anyview.blk.0.attn") == 1);
    CHECK(rows.count("adapter") == 1);
    CHECK(rows.count("metric") == 1);
    const size_t rank_at = out.find("sensitivity: one group at a time in q4_0");
    REQUIRE(rank_at != std::string::npos);
    std::vector<double> ranked;
    const std::vector<std::string> lines = lines_of(out.substr(rank_at));
    for (size_t i = 2; i < lines.size() && !lines[i].empty(); ++i) {
        std::istringstream ss(lines[i]);
        std::string rank, name;
        ss >> rank >> name;
        ranked.push_back(num(rows.at(name), "absrel"));
    }
    CHECK(ranked.size() == 26);
    for (size_t i = 1; i < ranked.size(); ++i) CHECK(ranked[i - 1] >= ranked[i]);

    // The proposal fits the budget, was evaluated, and its recipe file loads again.
    const CsvRow& prop = rows.at("proposed");
    CHECK(prop.at("kind") == "proposed");
    CHECK(num(prop, "file_bytes") <= 4520000);
    CHECK(num(prop, "absrel") > 0);
    CHECK(out.find("proposed recipe for a budget of 4.52 MB") != std::string::npos);
    std::ifstream rec(dir.path + "/proposed.txt");
    std::string first;
    std::getline(rec, first);
    CHECK(first == "* q4_0");
    std::string again_out, again_err;
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model() + " " + dir.path + "/clip.json --types f32 --recipe " +
                  dir.path + "/proposed.txt --quiet --threads 2",
              dir.path, &again_out, &again_err) == 0);
    CHECK(again_out.find("recipe:proposed.txt") != std::string::npos);
}

TEST_CASE("dd-quant-eval explains bad input") {
    Scratch dir;
    ddtest::write_tiny_clip(dir.path);
    const std::string clip = dir.path + "/clip.json";
    std::string out, err;
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model() + " " + clip + " --types q8_0,q3_k", dir.path, &out, &err) == 2);
    CHECK(err.find("unknown output type 'q3_k'") != std::string::npos);
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model(), dir.path, &out, &err) == 2);
    CHECK(err.find("expected MODEL_F32.gguf CLIP.json") != std::string::npos);
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model() + " " + clip + " --budget-gb 1", dir.path, &out, &err) == 2);
    CHECK(err.find("--budget-gb needs --sensitivity") != std::string::npos);

    std::ofstream(dir.path + "/bad.txt") << "anyview.* q8_0\nmetric.*\n";
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model() + " " + clip + " --types f32 --recipe " + dir.path + "/bad.txt",
              dir.path, &out, &err) == 1);
    CHECK(err.find("bad.txt:2: expected 'PATTERN TYPE'") != std::string::npos);
    CHECK(run(bin("dd-quant-eval") + " " + dir.path + "/missing.gguf " + clip, dir.path, &out, &err) == 1);
    CHECK(err.find("missing.gguf") != std::string::npos);
    CHECK(run(bin("dd-quant-eval") + " " + tiny_model() + " " + clip + " --types f32 --sensitivity", dir.path, &out,
              &err) == 1);
    CHECK(err.find("--sensitivity needs a type below f32") != std::string::npos);
}
