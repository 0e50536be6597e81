// The tools' shared argument parsing (examples/common/cli_args): whole-argument numbers only,
// and one usage-error form, exit code 2, from every tool.
#include <doctest/doctest.h>

#include <cstdint>
#include <string>

#include "cli_args.h"
#include "test_util.h"
#include "type_rules.h"

using namespace dd::cli;

TEST_CASE("parse_int: the whole argument, in range of long long") {
    long long n = -7;
    CHECK(parse_int("42", &n));
    CHECK(n == 42);
    CHECK(parse_int("-3", &n));
    CHECK(n == -3);
    n = -7;
    for (const char* bad : {"", "abc", "4x", "4 ", " 4", " ", "1.5", "99999999999999999999"}) {
        INFO(bad);
        CHECK_FALSE(parse_int(bad, &n));
    }
    CHECK(n == -7);  // untouched on failure
}

TEST_CASE("parse_u64: no sign, no trailing characters, no overflow") {
    uint64_t n = 0;
    CHECK(parse_u64("18446744073709551615", &n));
    CHECK(n == UINT64_MAX);
    for (const char* bad : {"", "-1", "+1", " 1", "18446744073709551616", "0x10", "7q"}) {
        INFO(bad);
        CHECK_FALSE(parse_u64(bad, &n));
    }
}

TEST_CASE("parse_double / parse_float: finite numbers in the target type") {
    double d = 0;
    CHECK(parse_double("0.25", &d));
    CHECK(d == 0.25);
    CHECK(parse_double("-1e3", &d));
    CHECK(d == -1000.0);
    for (const char* bad : {"", "abc", "1.5m", " 2", "nan", "inf", "1e400"}) {
        INFO(bad);
        CHECK_FALSE(parse_double(bad, &d));
    }
    float f = 0;
    CHECK(parse_float("80", &f));
    CHECK(f == 80.0f);
    CHECK(parse_double("1e39", &d));
    CHECK_FALSE(parse_float("1e39", &f));  // finite as a double, infinite as a float
}

TEST_CASE("Args walks options, values and positionals") {
    Args args("tool", {"--n", "12", "in.json", "--x", "0.5", "-", "--seed", "9"});
    REQUIRE(args.next());
    CHECK(args.is_option());
    CHECK(args.integer(0, 100) == 12);
    REQUIRE(args.next());
    CHECK(args.arg() == "in.json");
    CHECK_FALSE(args.is_option());
    REQUIRE(args.next());
    CHECK(args.number() == 0.5);
    REQUIRE(args.next());
    CHECK(args.is_option());  // "-" too: no tool reads standard input, so it is an unknown option
    REQUIRE(args.next());
    CHECK(args.unsigned64() == 9);
    CHECK_FALSE(args.next());
}

// A usage error ends the process, so it is checked through the tools, one of each kind.
TEST_CASE("usage errors: one line naming the option and the value, exit code 2") {
    struct Case { std::string cmd, message; };
    const Case cases[] = {
        {"dd-run clip.json --threads abc", "dd-run: --threads must be an integer in [0, 4096], got 'abc'\n"},
        {"dd-run clip.json --gpu 1x", "dd-run: --gpu must be an integer in [0, 255], got '1x'\n"},
        {"dd-run clip.json --seed -1", "dd-run: --seed must be an integer in [0, 4294967295], got '-1'\n"},
        {"dd-run clip.json --lidar-keep half", "dd-run: --lidar-keep must be a finite number, got 'half'\n"},
        {"dd-run clip.json --model", "dd-run: --model needs a value\n"},
        {"dd-run clip.json --out ''", "dd-run: --out needs a folder name\n"},
        {"dd-run clip.json --foo", "dd-run: unknown option '--foo' (see dd-run --help)\n"},
        {"dd-run --quiet", "dd-run: no clip given: dd-run CLIP.json|DIR [...] (see dd-run --help)\n"},
        {"dd-run clip.json --lidar-keep 2", "dd-run: --lidar-keep must be in (0, 1], got '2'\n"},
        {"dd-parity fixture --tol -1", "dd-parity: --tol must be >= 0\n"},
        {"dd-parity -", "dd-parity: unknown option '-'\n"},
        {"dd-synth --seed 0x1", "dd-synth: --seed must be an integer in [0, 2^64), got '0x1'\n"},
        {"dd-bench model m.gguf --frames 0", "dd-bench model: --frames must be an integer in [1, 1000], got '0'\n"},
        {"dd-bench ops --threads 1,two", "dd-bench ops: --threads takes counts in [1, 4096] separated by commas, got 'two'\n"},
        {"dd-bench ops --types f32,q9_9", "dd-bench ops: unknown --types entry 'q9_9'\n"},
        {"dd-bench ops --threads 1,,2",
         "dd-bench ops: --threads takes a comma-separated list without empty entries, got '1,,2'\n"},
        {"dd-bench ops --types f32,", "dd-bench ops: --types takes a comma-separated list without empty entries, got 'f32,'\n"},
        {"dd-bench ops --kernels fft", "dd-bench ops: unknown --kernels entry 'fft' (matmul, conv, attention)\n"},
        {"dd-convert --random --seed 12ab", "dd-convert: --seed must be an integer in [0, 2^64), got '12ab'\n(run dd-convert --help for usage)\n"},
        {"dd-quantize in.gguf --keep", "dd-quantize: --keep needs a value\n(run dd-quantize --help for usage)\n"},
        {"dd-quantize in.gguf out.gguf q9_9",
         "dd-quantize: TYPE: unknown output type 'q9_9' (expected one of " + dd::output_type_list() +
             ")\n(run dd-quantize --help for usage)\n"},
        {"dd-convert --random --type q9_9",
         "dd-convert: --type: unknown output type 'q9_9' (expected one of " + dd::output_type_list() +
             ")\n(run dd-convert --help for usage)\n"},
        {"dd-convert --random --keep x",
         "dd-convert: --keep 'x': expected PATTERN=TYPE, e.g. 'anyview.blk.*.attn.*=f16'\n(run dd-convert --help for usage)\n"},
        {"dd-quant-eval m.gguf c.json --threads -2",
         "dd-quant-eval: --threads must be an integer in [0, 4096], got '-2'\n(run dd-quant-eval --help for usage)\n"},
        {"dd-eval p g --trunc nan", "dd-eval: --trunc must be a positive number (metres), got 'nan' (see dd-eval --help)\n"},
        {"dd-nuscenes root1 root2", "dd-nuscenes: more than one DATAROOT (root1, root2)\n"},
    };
    for (const Case& c : cases) {
        INFO(c.cmd);
        std::string out;
        const size_t sp = c.cmd.find(' ');
        CHECK(ddtest::run_command(ddtest::tool(c.cmd.substr(0, sp).c_str()) + c.cmd.substr(sp), &out) == 2);
        CHECK(out == c.message);
    }
}

TEST_CASE("dd-bench model under a memory limit: one line, exit 1, no abort") {
    std::string out;
    const std::string cmd = "(ulimit -v 3000000; " + ddtest::tool("dd-bench") + " model " + ddtest::build_dir() +
                            "/gguf/drivingdepth-tiny-f32.gguf --frames 1000 --views 1000)";
    CHECK(ddtest::run_command(cmd, &out) == 1);
    CHECK(out == "dd-bench: out of memory (fewer --frames or --views need less)\n");
}
