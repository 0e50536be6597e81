// dd-nuscenes: nuScenes devkit tables → one clip.json per 4-frame window (pipeline.md §1), ready
// for dd-run. Reads the JSON tables itself; no Python, no devkit.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "cli_args.h"
#include "pipeline/nuscenes.h"
#include "tensor/error.h"

namespace {

void usage(FILE* f) {
    std::fprintf(f,
                 "usage: dd-nuscenes DATAROOT [--version v1.0-mini] [--scene NAME] --out DIR\n"
                 "  DATAROOT   nuScenes root (holds samples/ and the table folder VERSION/)\n"
                 "  --version  table folder under DATAROOT (default v1.0-mini)\n"
                 "  --scene    only this scene, e.g. scene-0061 (default: every scene)\n"
                 "  --out      where the clip.json files go (DIR/<scene>_<start>.json)\n"
                 "Clips: 4 consecutive key frames, stride 1, every frame with LIDAR_TOP and the 6 cameras.\n");
}

} // namespace

int main(int argc, char** argv) {
    std::string root, out;
    dd::NuscenesOptions opt;
    dd::cli::Args args("dd-nuscenes", argc, argv);
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "-h" || a == "--help") {
            usage(stdout);
            return 0;
        } else if (a == "--version") {
            opt.version = args.value();
        } else if (a == "--scene") {
            opt.scene = args.value();
        } else if (a == "--out") {
            out = args.value();
        } else if (args.is_option()) {
            std::fprintf(stderr, "dd-nuscenes: unknown option %s\n", a.c_str());
            usage(stderr);
            return 2;
        } else if (root.empty()) {
            root = a;
        } else {
            args.fail("more than one DATAROOT (" + root + ", " + a + ")");
        }
    }
    if (root.empty() || out.empty()) {
        usage(stderr);
        return 2;
    }
    try {
        const dd::NuscenesResult r = dd::write_nuscenes_clips(root, out, opt);
        std::printf("dd-nuscenes: wrote %zu clip(s) to %s (%d scene(s); skipped %d short scene(s), %d incomplete clip(s))\n",
                    r.files.size(), out.c_str(), r.scenes, r.short_scenes, r.incomplete_clips);
    } catch (const dd::Error& e) {
        std::fprintf(stderr, "dd-nuscenes: %s\n", e.what());
        return 2;
    }
    return 0;
}
