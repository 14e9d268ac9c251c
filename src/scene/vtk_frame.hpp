// One VTK PolyData frame (.vtp): the particles as points, one vertex cell each, and point
// arrays. ASCII (17 significant digits, every double reads back as itself) or VTK's raw
// binary appended encoding (UInt64 block headers, the host's byte order), which VTK's readers and
// ParaView read and which a flow's many frames want: 8 bytes a value instead of about 24, and
// no formatting.
#ifndef IFPM_SCENE_VTK_FRAME_HPP
#define IFPM_SCENE_VTK_FRAME_HPP

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace ifpm::scene {

enum class VtkEncoding { ascii, binary };

struct VtkArray {
  std::string name;
  std::size_t components = 1;       // 1 or 3
  std::vector<double> values;       // Float64: n*components
  std::vector<std::uint8_t> bytes;  // UInt8 (when values is empty): n*components
};

// Writes the frame of n points (positions: n*dim, padded to 3 coordinates); throws SceneError
// naming the file it cannot write. scalars names the array ParaView colours by ("" for none).
void write_vtk_frame(const std::string &path, VtkEncoding encoding, std::size_t dim,
                     const std::vector<double> &positions, const std::vector<VtkArray> &arrays,
                     const std::string &scalars);

}  // namespace ifpm::scene

#endif
