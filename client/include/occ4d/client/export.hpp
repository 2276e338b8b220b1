#pragma once
// occ4d::client::ExportClient: asks an occ4d-server to export its time layers (PCD / PLY / .bt /
// .ot written under the server's export directory, or those files' bytes streamed back) and to render them
// (BEV PNG, a strip of future layers, an animated GIF). Synchronous calls with timeouts; DDS stays
// inside (PIMPL). Thread-safe like Client.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "occ4d/client/types.hpp"

namespace occ4d::client {

/// Which layers: `keys` empty = all (export) or the current and future layers (render). Keys are
/// k = round(t / layer_dt); with `relative` they count steps after the newest layer (0 = now), and
/// an export names its files (and reports streamed layers) by that offset: layer_+0_... is now.
struct ExportOptions {
  std::vector<int64_t> keys;
  bool relative = false;
  bool ego_frame = false;            ///< points in the newest ego frame instead of the world frame
  std::vector<std::string> formats;  ///< empty = {"pcd"} (binary PCD); see docs/EXPORT.md
  std::string prefix;                ///< relative to the server's export directory, e.g. "run1/"
};

struct StreamedLayer {
  int64_t key = 0;     ///< the layer's key, or its offset from the present (relative)
  double t = 0.0;      ///< the layer's absolute time (s)
  std::string format;  ///< pcd_ascii, pcd_binary, pcd_binary_compressed, ply_ascii, ply_binary, bt, ot
  std::vector<uint8_t> bytes;  ///< the complete file, as the server would have written it
};

/// The name `occ4d export --stream --out DIR` and the Python module's export(stream=True, out=DIR)
/// give a streamed layer: "<prefix>layer_+3_t1.500s[_<format>].<ext>", the format only when
/// several were asked for, the extension of the format's file (pcd, ply, bt, ot).
std::string streamedFileName(const std::string& prefix, const StreamedLayer& layer, bool with_format);

struct RenderOptions {
  std::vector<int64_t> keys;
  bool relative = false;
  std::string mode = "bev";  ///< "bev" (one layer), "strip" (side by side) or "gif" (animation)
  double range_m = 0.0;      ///< half-width of the view (m); 0 = server default (51.2)
  double px_per_m = 0.0;     ///< 0 = server default (5)
};

struct RenderedImage {
  std::vector<uint8_t> bytes;
  std::string mime;  ///< image/png or image/gif
};

class ExportClient {
 public:
  /// Joins the domain and waits up to options.timeout for a server; each call then waits up to
  /// `call_timeout` for its reply (exports and renders take longer than queries).
  explicit ExportClient(Options options = {},
                        std::chrono::milliseconds call_timeout = std::chrono::seconds(60));
  ~ExportClient();
  ExportClient(const ExportClient&) = delete;
  ExportClient& operator=(const ExportClient&) = delete;

  /// Files the server wrote, relative to its export directory. Throws Error(kBadRequest) with the
  /// server's reason for an unknown format, a prefix escaping the directory or an unknown key.
  std::vector<std::string> exportLayers(const ExportOptions& options);
  /// The layers' files as bytes, in any export format (empty = binary PCD), nothing written.
  std::vector<StreamedLayer> streamLayers(const ExportOptions& options);
  /// A PNG (bev, strip) or GIF (gif) of the layers, rendered by the server in the ego frame.
  std::vector<uint8_t> render(const RenderOptions& options);
  RenderedImage renderImage(const RenderOptions& options);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace occ4d::client
