// occ4d export | render

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "occ4d/client/export.hpp"

namespace occ4d::cli {

namespace {

namespace fs = std::filesystem;

struct LayerFlags {
  std::string layers = "all";
  bool relative = false;
  double call_timeout_s = 300.0;  // octrees with free space take seconds per layer
};

void addLayerFlags(CLI::App* cmd, LayerFlags& f, const std::string& all_means) {
  cmd->add_option("--layers", f.layers,
                  "layer keys k = round(t / layer_dt), comma-separated (e.g. 3,4,5 or -1,0,1), or 'all' = " +
                      all_means + "; 'occ4d status' lists the keys")
      ->capture_default_str();
  cmd->add_flag("--relative", f.relative,
                "--layers count steps after the newest layer (0 = now, 1 = +layer_dt, ...)");
  cmd->add_option("--call-timeout-s", f.call_timeout_s, "how long to wait for the server's answer (s)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 3600.0));
}

std::vector<int64_t> parseKeys(const std::string& text) {
  std::vector<int64_t> keys;
  if (text == "all" || text.empty()) return keys;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t used = 0;
    long long k = 0;
    try {
      k = std::stoll(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size())
      throw std::runtime_error("--layers: '" + item +
                               "' is not an integer layer key (give e.g. 3,4,5 or 'all')");
    keys.push_back(k);
  }
  return keys;
}

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

void writeBytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write " + path.string());
  out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  if (!out) throw std::runtime_error("writing " + path.string() + " failed");
}

template <typename Fn>
void withExportClient(GlobalOptions& g, const LayerFlags& f, Fn&& fn) {
  try {
    client::ExportClient c(g.clientOptions(), std::chrono::milliseconds(int64_t(f.call_timeout_s * 1000.0)));
    fn(c);
  } catch (const std::exception& e) {
    std::cerr << "occ4d: " << e.what() << "\n";
    g.exit_code = 1;
  }
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

struct ExportFlags {
  LayerFlags layer;
  bool ego = false;
  std::string formats = "pcd";
  std::string prefix;
  bool stream = false;
  std::string out_dir;
};

/// export (not --stream): the server writes the files under its export directory.
void exportOnServer(client::ExportClient& c, const client::ExportOptions& o, bool json) {
  const auto written = c.exportLayers(o);
  if (json) {
    std::cout << nlohmann::json{{"written", written}}.dump(2) << "\n";
  } else {
    std::cout << "wrote " << written.size() << " file" << (written.size() == 1 ? "" : "s")
              << " under the server's export directory:\n";
    for (const auto& w : written) std::cout << "  " << w << "\n";
  }
}

/// export --stream --out DIR: the server sends the files' bytes back and they are written under DIR.
void exportStreamed(client::ExportClient& c, const client::ExportOptions& o, const ExportFlags& f,
                    bool json) {
  const auto layers = c.streamLayers(o);
  const fs::path out(f.out_dir);
  fs::create_directories(out);
  const bool with_format = o.formats.size() > 1;
  nlohmann::json files = nlohmann::json::array();
  std::vector<std::string> paths;
  for (const auto& l : layers) {
    const fs::path p = out / client::streamedFileName(f.prefix, l, with_format);
    if (p.has_parent_path()) fs::create_directories(p.parent_path());
    writeBytes(p, l.bytes);
    files.push_back(
        {{"key", l.key}, {"t", l.t}, {"format", l.format}, {"bytes", l.bytes.size()}, {"path", p.string()}});
    paths.push_back(p.string());
  }
  if (json) {
    std::cout << nlohmann::json{{"files", files}}.dump(2) << "\n";
  } else {
    std::cout << "streamed " << layers.size() << " layer file" << (layers.size() == 1 ? "" : "s") << ":\n";
    for (size_t i = 0; i < layers.size(); ++i)
      std::cout << "  " << paths[i] << "  (key " << layers[i].key << ", t = " << layers[i].t << " s, "
                << layers[i].bytes.size() << " bytes)\n";
  }
}

/// occ4d export: time layers as files, written by the server or streamed back.
void addExportCommand(CLI::App& app, GlobalOptions& g) {
  auto ef = std::make_shared<ExportFlags>();
  auto* exp = app.add_subcommand(
      "export",
      "export time layers as PCD/PLY (fields x y z label probability flow_x flow_y flow_z t) and OctoMap "
      ".bt/.ot. "
      "The server writes them under its export_dir (config key; names cannot escape it) and prints the paths "
      "relative to it; --stream --out DIR brings the files' bytes back and writes them here instead. With "
      "--relative, files are named by the layers' offsets from the present (layer_+0_... is now).");
  addLayerFlags(exp, ef->layer, "every layer in the map");
  exp->add_flag("--ego", ef->ego,
                "points in the newest ego frame (x forward, y left) instead of the world frame");
  exp->add_option("--format", ef->formats,
                  "comma-separated: pcd (= pcd_binary), pcd_ascii, pcd_binary, pcd_binary_compressed, ply (= "
                  "ply_binary), "
                  "ply_ascii, ply_binary, bt, ot; one file per layer and format")
      ->capture_default_str();
  exp->add_option("--prefix", ef->prefix,
                  "file name prefix, relative to the export directory; a trailing '/' makes a sub-directory "
                  "(e.g. run1/)");
  auto* stream_flag = exp->add_flag(
      "--stream", ef->stream, "send the files' bytes back instead of writing on the server (needs --out)");
  exp->add_option("--out", ef->out_dir, "with --stream: local directory for the files (created if missing)")
      ->needs(stream_flag);
  exp->callback([&g, ef] {
    if (ef->stream && ef->out_dir.empty()) {
      std::cerr << "occ4d: export --stream needs --out DIR (where to write the streamed files)\n";
      g.exit_code = 1;
      return;
    }
    withExportClient(g, ef->layer, [&](client::ExportClient& c) {
      client::ExportOptions o;
      o.keys = parseKeys(ef->layer.layers);
      o.relative = ef->layer.relative;
      o.ego_frame = ef->ego;
      o.formats = splitList(ef->formats);
      o.prefix = ef->prefix;
      if (ef->stream)
        exportStreamed(c, o, *ef, g.json);
      else
        exportOnServer(c, o, g.json);
    });
  });
}

struct RenderFlags {
  LayerFlags layer;
  std::string mode;
  std::string out;
  double range_m = 0.0, px_per_m = 0.0;
};

/// render: the server's image of the layers, written to --out.
void renderToFile(client::ExportClient& c, const RenderFlags& f, const std::string& mode, bool json) {
  client::RenderOptions o;
  o.keys = parseKeys(f.layer.layers);
  o.relative = f.layer.relative;
  o.mode = mode;
  o.range_m = f.range_m;
  o.px_per_m = f.px_per_m;
  const client::RenderedImage img = c.renderImage(o);
  const fs::path out(f.out);
  if (out.has_parent_path()) fs::create_directories(out.parent_path());
  writeBytes(out, img.bytes);
  if (json)
    std::cout << nlohmann::json{{"out", f.out},
                                {"mode", mode},
                                {"mime", img.mime},
                                {"bytes", img.bytes.size()}}
                     .dump(2)
              << "\n";
  else
    std::cout << "wrote " << f.out << " (" << mode << ", " << img.mime << ", " << img.bytes.size()
              << " bytes)\n";
}

/// occ4d render: a PNG or GIF of the layers in the newest ego frame.
void addRenderCommand(CLI::App& app, GlobalOptions& g) {
  auto rf = std::make_shared<RenderFlags>();
  auto* ren = app.add_subcommand(
      "render",
      "picture the layers in the newest ego frame (x forward = up): bev = one layer as PNG, strip = layers "
      "side by "
      "side as PNG, gif = an animation over the layers. The server renders; the image is written here.");
  addLayerFlags(ren, rf->layer, "the current and future layers (bev: the current one)");
  ren->add_option("--mode", rf->mode, "bev, strip or gif; default: gif when --out ends in .gif, else bev")
      ->check(CLI::IsMember({"bev", "strip", "gif"}));
  ren->add_option("--out,-o", rf->out, "output file: .png (bev, strip) or .gif (gif)")->required();
  ren->add_option("--range", rf->range_m, "half-width of the view (m); default 51.2");
  ren->add_option("--px-per-m", rf->px_per_m, "image resolution (pixels per metre); default 5");
  ren->callback([&g, rf] {
    const std::string mode = !rf->mode.empty() ? rf->mode : (endsWith(rf->out, ".gif") ? "gif" : "bev");
    if ((mode == "gif") != endsWith(rf->out, ".gif")) {
      std::cerr << "occ4d: render --mode " << mode << " makes a " << (mode == "gif" ? "GIF" : "PNG")
                << "; name the output ." << (mode == "gif" ? "gif" : "png") << " (got '" << rf->out << "')\n";
      g.exit_code = 1;
      return;
    }
    withExportClient(g, rf->layer, [&](client::ExportClient& c) { renderToFile(c, *rf, mode, g.json); });
  });
}

}  // namespace

void registerExportCommands(CLI::App& app, GlobalOptions& g) {
  addExportCommand(app, g);
  addRenderCommand(app, g);
}

}  // namespace occ4d::cli
