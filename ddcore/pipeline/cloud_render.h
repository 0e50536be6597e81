// A bird's-eye picture of a clip's depth point cloud, so a run can be looked at without a PLY
// viewer: every non-sky pixel of every view unprojected to the world and splatted onto the
// ground plane around the first camera, coloured by the image, nearest-to-the-sky point on top.
#pragma once
#include <string>
#include <vector>

#include "ply_writer.h"

namespace dd {

// `size` × `size` RGB image covering ±range metres around view 0's camera, "up" taken as the
// first camera's −y axis (OpenCV cameras: y points down), view 0 looking to the top of the image.
std::vector<uint8_t> render_bird_eye(const std::vector<CloudView>& views, int size, float range);

void write_bird_eye_png(const std::string& path, const std::vector<CloudView>& views, int size = 512,
                        float range = 40.0f);

} // namespace dd
