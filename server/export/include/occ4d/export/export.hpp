#pragma once
// Writing a LayerCloud to the file formats robotics tools open: PCD and PLY (through PCL, every
// LayerPoint field), OctoMap .bt (occupancy) and .ot (ColorOcTree coloured by class), plus the
// readers the tests use to prove the round trip. Every function validates its input and returns
// a failed Status (or StatusOr) with a message instead of throwing or writing a half file.
//
// PCL headers stay in the .cpp files (they are slow to compile); this header is plain C++.

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::exporter {

/// The layer types live in model/core (occ4d::LayerCloud); these names are kept for code that
/// still spells them exporter::LayerCloud (tools/bench/suite_export.cpp).
using occ4d::LayerCloud;
using occ4d::LayerPoint;

enum class PcdEncoding { kAscii, kBinary, kBinaryCompressed };
enum class PlyEncoding { kAscii, kBinary };

/// Every format export can write; one file per layer.
enum class ExportFormat { kPcdAscii, kPcdBinary, kPcdBinaryCompressed, kPlyAscii, kPlyBinary, kBt, kOt };

/// "pcd" (= binary), "pcd_ascii", "pcd_binary", "pcd_binary_compressed", "ply" (= binary),
/// "ply_ascii", "ply_binary", "bt", "ot". nullopt for anything else.
std::optional<ExportFormat> exportFormatFromName(std::string_view name);
std::string_view exportFormatName(ExportFormat f);
/// ".pcd", ".ply", ".bt" or ".ot".
std::string_view exportFormatExtension(ExportFormat f);

/// Checks what every writer needs: finite coordinates, probability in [0,1], label 0..16,
/// resolution > 0. The Status says which point is wrong and why.
Status validateCloud(const LayerCloud& cloud);

// ---- PCL: fields x y z label probability flow_x flow_y flow_z t --------------------------------
// In the file `label` is an unsigned 32-bit field (PCL's own convention for labels, see
// pcl::PointXYZL), so all nine fields are 4 bytes and the record has no padding.

Status writePcd(const LayerCloud& cloud, const std::string& path, PcdEncoding encoding);
Status writePly(const LayerCloud& cloud, const std::string& path, PlyEncoding encoding);
/// Reads a PCD/PLY written by writePcd/writePly (or any file with those nine fields; a missing
/// field is an error). Neither format has a place PCL fills with our frame or voxel size, so the
/// result's `frame` is "" (the caller knows what it exported) and `resolution` is estimated as the
/// smallest spacing between distinct x, y or z values (voxel centres), 0 for a single point.
StatusOr<LayerCloud> readPcd(const std::string& path);
StatusOr<LayerCloud> readPly(const std::string& path);

/// The same bytes writePcd would put in a file, in memory: for streaming a layer back to a DDS
/// client instead of writing it under the export directory.
StatusOr<std::string> encodePcd(const LayerCloud& cloud, PcdEncoding encoding);

// ---- OctoMap ------------------------------------------------------------------------------------
// Both build a tree at cloud.resolution with each voxel's log-odds = logit(probability), and write
// it as built (writeBinaryConst / write; writeBinary would convert it to maximum likelihood). The
// one-cloud writers do not prune, so every voxel of the layer is its own leaf in the file.
// Points that fall into the same octree voxel keep the highest probability.
// Probabilities are clamped to [kMinProbability, kMaxProbability] first: OctoMap clamps log-odds
// on insertion, and logit(0) / logit(1) are infinite.
inline constexpr double kMinProbability = 0.001;
inline constexpr double kMaxProbability = 0.999;

/// .bt keeps only the three states per voxel (occupied if p >= 0.5, free otherwise, unknown where
/// there is no point): that is the format. Use .ot to keep probabilities and classes.
Status writeBt(const LayerCloud& cloud, const std::string& path);
/// .ot (ColorOcTree): full log-odds per voxel, colour = classColor(label) (nuScenes-Occupancy palette).
Status writeOt(const LayerCloud& cloud, const std::string& path);

/// .bt / .ot of a layer with its observed free space, as the map answers it: every point of
/// `occupied` is written occupied and every point of `free` free. Each keeps logit(p) unless
/// that lies on the other side of OctoMap's fixed rule (occupied iff p >= 0.5; the map's own
/// threshold is `fusion.occupied_threshold`, above which it answers occupied): then it is moved
/// just across (0.5 for occupied, 0.49999975 for free), so octomap tools count the states the
/// server answers. Voxels absent from both are unknown. An occupied and a free point in one
/// octree voxel (a yawed ego frame re-quantised) leave it occupied. These trees are pruned
/// (losslessly: eight equal siblings become one leaf, the same colour for .ot), since a layer's
/// free space is millions of mostly equal voxels; readers expand a pruned leaf to its voxels.
Status writeBt(const LayerCloud& occupied, const LayerCloud& free, const std::string& path);
Status writeOt(const LayerCloud& occupied, const LayerCloud& free, const std::string& path);

/// Reads back a .bt: one point per leaf voxel (pruned inner nodes are expanded to voxels), with
/// the tree's probability (OctoMap stores the clamping thresholds for binary trees), label 0.
StatusOr<LayerCloud> readBt(const std::string& path);
/// Reads back a ColorOcTree .ot: one point per leaf voxel with its probability; label recovered
/// from the colour (palette colours are unique), 0 if the colour is not in the palette.
StatusOr<LayerCloud> readOt(const std::string& path);

// ---- frames and files ---------------------------------------------------------------------------

/// Re-expresses a cloud in another frame: positions by the full transform, flow vectors by its
/// rotation only (they are displacements). `T_target_source` maps points of cloud.frame into
/// `target_frame`. Used for "export in the ego frame" with T_ego_world = T_world_ego.inverse().
LayerCloud transformCloud(const LayerCloud& cloud, const Eigen::Isometry3d& T_target_source,
                          const std::string& target_frame);

/// Writes one layer in one format (dispatch over the writers above).
Status writeLayer(const LayerCloud& cloud, const std::string& path, ExportFormat format);
/// With `free` (not null): the layer with its observed free voxels, writeBt / writeOt with free
/// space (every point of `cloud` occupied, of `free` free); PCD and PLY hold `cloud` only.
Status writeLayer(const LayerCloud& cloud, const LayerCloud* free, const std::string& path,
                  ExportFormat format);

/// The bytes writeLayer would put in a file, in memory: for streaming a layer back to a DDS client
/// in any format (PCD through encodePcd, the others written to a private temporary file and read).
StatusOr<std::string> encodeLayer(const LayerCloud& cloud, const LayerCloud* free, ExportFormat format);

/// Resolves `requested` (a relative name a client sent, e.g. "run1/layer_+1.5.pcd") under
/// `export_dir`. Refuses: empty names, absolute paths, any ".." component, NUL bytes, and any
/// path whose existing part resolves (through symlinks) outside export_dir. Creates no files or
/// directories. Returns the absolute, normalised path to write to.
StatusOr<std::string> resolveExportPath(const std::string& export_dir, const std::string& requested);

/// Conventional file name of one layer: "<prefix>layer_<key>_t<t>s<encoding>.<ext>", e.g.
/// "layer_+3_t1.500s.pcd" (key = round(t/Δ) as in docs/DESIGN.md, signed so past layers sort apart).
/// <encoding> is empty for binary PCD/PLY and the octrees, "_ascii" for ascii PCD/PLY and
/// "_binary_compressed" for compressed PCD, so every format of one layer has its own file.
std::string layerFileName(const std::string& prefix, long long layer_key, double t, ExportFormat f);

/// One layer of a multi-layer export: the key its files are named by (round(t/Δ), or its offset
/// from the present for a relative export), time and points. With `with_free_space`, `cloud`
/// holds the voxels that answer occupied and `free` those that answer free, and .bt / .ot write
/// each in its state (writeBt / writeOt with free space); without, .bt / .ot take each point's
/// state from its probability (writeBt(cloud)). PCD and PLY hold `cloud` only.
struct KeyedLayer {
  long long key = 0;
  double t = 0;
  LayerCloud cloud;
  LayerCloud free{};  // a default initialiser: callers may brace-initialise key, t and cloud only
  bool with_free_space = false;
};

/// Writes every layer in every format under `export_dir`/`relative_prefix` (e.g. "" or
/// "run7/" or "auto/20261213T130000_"), naming files with layerFileName. The prefix goes through
/// resolveExportPath like any client-chosen name; missing sub-directories are created inside the
/// export directory. Stops at the first failure (the Status says which file) and returns the
/// paths written so far in `written` (also on failure). This is the call behind `occ4d export`
/// (one layer, several or all) and the periodic auto-export.
Status exportLayers(const std::string& export_dir, const std::string& relative_prefix,
                    const std::vector<KeyedLayer>& layers, const std::vector<ExportFormat>& formats,
                    std::vector<std::string>* written);

/// The periodic auto-export of the server config: off by default.
struct AutoExportOptions {
  bool enabled = false;
  double period_s = 30.0;                            ///< seconds between exports
  std::vector<std::string> formats = {"pcd", "ot"};  ///< exportFormatFromName names
  std::string subdir = "auto";                       ///< under the export directory
  std::string frame = "world";                       ///< "world" or "ego"
  int keep_last = 10;  ///< auto-export runs kept (see pruneOldExports); 0 = keep all
};
/// period_s in [1, 86400], known format names (at least one), frame world|ego, keep_last >= 0,
/// subdir a safe relative name.
Status validateAutoExportOptions(const AutoExportOptions& options);

/// Retention for the auto-export: the server writes each run into its own directory
/// `<subdir>/<UTC stamp>/` (names that sort by time, e.g. 20261213T130000Z); this deletes all but
/// the `keep_last` newest entries of export_dir/subdir (0 = delete nothing). Only entries inside
/// the export directory are touched (subdir goes through resolveExportPath). Returns the number
/// removed, or why not.
StatusOr<int> pruneOldExports(const std::string& export_dir, const std::string& subdir, int keep_last);

}  // namespace occ4d::exporter
