#include "vtk_frame.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>

#include "output.hpp"
#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

using FilePtr = std::unique_ptr<std::FILE, int (*)(std::FILE *)>;

// One array of the frame, whatever its type: its bytes when binary, its text when ASCII.
struct Block {
  const char *type;
  std::string name;
  std::size_t components;
  const void *data;
  std::size_t count, width;  // values, bytes per value
};

void write_ascii_values(std::FILE *out, const Block &block) {
  const std::size_t per_line = block.width == 8 ? 6 : 32;
  for (std::size_t i = 0; i < block.count; ++i) {
    std::fputs(i % per_line == 0 ? (i ? "\n          " : "          ") : " ", out);
    if (std::strcmp(block.type, "Float64") == 0)
      std::fprintf(out, "%.17g", static_cast<const double *>(block.data)[i]);
    else if (std::strcmp(block.type, "Int64") == 0)
      std::fprintf(out, "%lld", static_cast<long long>(static_cast<const std::int64_t *>(block.data)[i]));
    else
      std::fprintf(out, "%u", static_cast<unsigned>(static_cast<const std::uint8_t *>(block.data)[i]));
  }
  std::fputs("\n", out);
}

}  // namespace

void write_vtk_frame(const std::string &path, VtkEncoding encoding, std::size_t dim,
                     const std::vector<double> &positions, const std::vector<VtkArray> &arrays,
                     const std::string &scalars) {
  const std::size_t n = positions.size() / dim;
  std::vector<double> points(3 * n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < dim; ++d) points[3 * i + d] = positions[i * dim + d];
  std::vector<std::int64_t> connectivity(n), offsets(n);
  for (std::size_t i = 0; i < n; ++i) connectivity[i] = static_cast<std::int64_t>(i), offsets[i] = static_cast<std::int64_t>(i + 1);

  std::vector<Block> point_data;
  for (const VtkArray &array : arrays) {
    if (array.values.empty())
      point_data.push_back({"UInt8", array.name, array.components, array.bytes.data(), array.bytes.size(), 1});
    else
      point_data.push_back({"Float64", array.name, array.components, array.values.data(), array.values.size(), 8});
  }
  const Block point_block{"Float64", "", 3, points.data(), points.size(), 8};
  const Block cell_blocks[2] = {{"Int64", "connectivity", 1, connectivity.data(), n, 8},
                                {"Int64", "offsets", 1, offsets.data(), n, 8}};

  create_parent_directories(path);
  FilePtr file(std::fopen(path.c_str(), encoding == VtkEncoding::binary ? "wb" : "w"), std::fclose);
  if (!file) throw SceneError("cannot write '" + path + "': " + std::strerror(errno));
  std::FILE *out = file.get();
  const bool binary = encoding == VtkEncoding::binary;
  std::uint64_t offset = 0;  // of the next block in the appended data
  const auto header = [&](const Block &block) {
    std::fprintf(out, "        <DataArray type=\"%s\"", block.type);
    if (!block.name.empty()) std::fprintf(out, " Name=\"%s\"", block.name.c_str());
    if (block.components != 1) std::fprintf(out, " NumberOfComponents=\"%zu\"", block.components);
    if (binary) {
      std::fprintf(out, " format=\"appended\" offset=\"%llu\"/>\n", static_cast<unsigned long long>(offset));
      offset += sizeof(std::uint64_t) + block.count * block.width;
    } else {
      std::fprintf(out, " format=\"ascii\">\n");
      write_ascii_values(out, block);
      std::fprintf(out, "        </DataArray>\n");
    }
  };
  std::fprintf(out, "<?xml version=\"1.0\"?>\n");
  const std::uint16_t probe = 1;
  const bool little_endian = *reinterpret_cast<const unsigned char *>(&probe) == 1;
  std::fprintf(out, "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"%s\" header_type=\"UInt64\">\n",
               little_endian ? "LittleEndian" : "BigEndian");
  std::fprintf(out, "  <PolyData>\n");
  std::fprintf(out, "    <Piece NumberOfPoints=\"%zu\" NumberOfVerts=\"%zu\" NumberOfLines=\"0\" "
                    "NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n", n, n);
  if (scalars.empty())
    std::fprintf(out, "      <PointData>\n");
  else
    std::fprintf(out, "      <PointData Scalars=\"%s\">\n", scalars.c_str());
  for (const Block &block : point_data) header(block);
  std::fprintf(out, "      </PointData>\n      <Points>\n");
  header(point_block);
  std::fprintf(out, "      </Points>\n      <Verts>\n");
  for (const Block &block : cell_blocks) header(block);
  std::fprintf(out, "      </Verts>\n    </Piece>\n  </PolyData>\n");
  if (binary) {
    // Raw blocks: a UInt64 byte count, then the values as they are in memory (byte_order).
    std::fprintf(out, "  <AppendedData encoding=\"raw\">\n   _");
    const auto raw = [&](const Block &block) {
      const std::uint64_t bytes = block.count * block.width;
      std::fwrite(&bytes, sizeof bytes, 1, out);
      if (bytes) std::fwrite(block.data, 1, bytes, out);
    };
    for (const Block &block : point_data) raw(block);
    raw(point_block);
    for (const Block &block : cell_blocks) raw(block);
    std::fprintf(out, "\n  </AppendedData>\n");
  }
  std::fprintf(out, "</VTKFile>\n");
  const bool failed = std::ferror(out) != 0;
  if (std::fclose(file.release()) != 0 || failed) throw SceneError("error writing '" + path + "'");
}

}  // namespace ifpm::scene
