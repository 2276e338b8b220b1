// occ4d-import: a real LiDAR sequence in occ4d's import format (docs/IMPORT.md) -> a sequence set
// in the simulator's directory format (docs/SIMULATOR.md), one sequence per window of h + 1 + f
// consecutive frames.

#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "occ4d/import/importer.hpp"
#include "occ4d/import/input.hpp"
#include "occ4d/import/pandaset.hpp"
#include "occ4d/sim/progress.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using nlohmann::ordered_json;

namespace {

constexpr const char* kDescription =
    "occ4d-import: turns a real LiDAR sequence (occ4d's import format: sequence.json + frame_NN/ with\n"
    "points.npy, labels.npy, boxes.npy, box_class.npy, box_instance.npy; docs/IMPORT.md) into a\n"
    "sequence set in the simulator's format (docs/SIMULATOR.md) that occ4d-eval, occ4d-forecast-eval,\n"
    "occ4d-plan-eval and occ4d-replay read. Every window of h past + present + f future frames is one\n"
    "sequence (11 frames, h = 2, f = 4: 5 sequences). Ground truth: the static scene aggregated over\n"
    "the whole sequence, objects from their points aggregated in their boxes, Cam4DOcc's box-filled\n"
    "inflated occupancy, instance ids, backward centripetal flow from the box tracks. Observations\n"
    "(t <= 0): each frame's own sweep, with the cells its rays observed (visibility mask).\n"
    "A PandaSet scene in its devkit layout (lidar/, annotations/) is read too (--format; it needs\n"
    "python3-pandas): converted into the import format in a temporary directory, then imported.\n\n"
    "Examples: occ4d-import /work/shared/data/nuscenes-lidarseg-sequence -o /tmp/real-coarse\n"
    "          occ4d-import /work/shared/data/pandaset-002 -o /tmp/pandaset-coarse";

/// PandaSet's grid origin: this far above the road, where the grids and the simulator expect a
/// LiDAR (nuScenes' 1.84 m), whatever the real sensor's height (PandaSet's pose: 0.28 m).
constexpr double kPandaSetSensorHeight = 1.84;

std::string pct(size_t part, size_t whole) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << (whole ? 100.0 * double(part) / double(whole) : 0.0) << " %";
  return s.str();
}

Status addImportBlock(const fs::path& manifest, const ordered_json& block) {
  std::ifstream in(manifest);
  ordered_json m;
  try {
    m = ordered_json::parse(in);
  } catch (const std::exception& e) {
    return Status::error(manifest.string() + ": " + e.what());
  }
  // The simulator's noise model does not apply: say what the observations are instead.
  m["observation_model"] = {
      {"enabled", true},
      {"kind", "lidar-sweep"},
      {"note",
       "the frame's own LiDAR sweep, probability 1; observed_mask by ray casting from the LiDAR origin"}};
  m["import"] = block;
  std::ofstream out(manifest, std::ios::trunc);
  out << m.dump(1) << "\n";
  if (!out) return Status::error("cannot write " + manifest.string());
  return Status::success();
}

struct ImportOptions {
  std::string input, out_dir, grid_name = "coarse", format = "auto";
  import::ImportParams params;
  bool full_pose = false, quiet = false, force = false;
  double sensor_height = 0;
  bool sensor_height_given = false;
  int keyframe_step = 1, pandaset_sensor = 0;
  bool pandaset = false;  // the input's format, once detected
};

// The options; the returned one is --sensor-height (whether it was given).
CLI::Option* addOptions(CLI::App& app, ImportOptions& o) {
  app.add_option("input", o.input,
                 "directory in occ4d's import format (holds sequence.json) or a PandaSet scene (lidar/, "
                 "annotations/)")
      ->required();
  app.add_option("-o,--out", o.out_dir, "output directory: one seq_NNNNN/ per window, plus dataset.json")
      ->required();
  app.add_option("--grid", o.grid_name,
                 "coarse (200x200x16 at 0.512 m x 0.5 m) or fine (512x512x40 at 0.2 m)")
      ->check(CLI::IsMember({"coarse", "fine"}))
      ->capture_default_str();
  app.add_option("--history", o.params.history, "past frames h per window")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  app.add_option("--future", o.params.future, "future frames f per window")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  app.add_flag(
      "--full-pose", o.full_pose,
      "use the ego poses as recorded (roll and pitch too) instead of gravity-aligned (yaw-only) ones");
  app.add_flag("--observe-all", o.params.observe_all,
               "write observations (single sweeps with their visibility mask) for the future frames too");
  app.add_option(
         "--format", o.format,
         "input layout: auto (sequence.json: occ4d; lidar/ + annotations/: PandaSet), occ4d or pandaset")
      ->check(CLI::IsMember({"auto", "occ4d", "pandaset"}))
      ->capture_default_str();
  CLI::Option* height_opt =
      app.add_option("--sensor-height", o.sensor_height,
                     "put the grid frame's origin M m above the road (the ego origin); default: the LiDAR's "
                     "own height for occ4d's format (nuScenes 1.84 m), 1.84 m for PandaSet (its LiDAR pose "
                     "is 0.28 m above the road)")
          ->check(CLI::Range(0.01, 10.0));
  app.add_option("--keyframe-step", o.keyframe_step,
                 "use every N-th input frame (PandaSet: of its 2 Hz keyframes, so 2 gives 1 Hz)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  app.add_option("--pandaset-sensor", o.pandaset_sensor,
                 "PandaSet LiDAR: 0 = the 360 deg Pandar64, 1 = the forward PandarGT")
      ->check(CLI::IsMember({0, 1}))
      ->capture_default_str();
  app.add_flag("-q,--quiet", o.quiet, "no progress bar");
  app.add_flag("-f,--force", o.force, "write into a directory that already holds a set");
  return height_opt;
}

// Settles what the options leave open (grid, format, sensor height) and checks them and the
// output directory; 0, or the exit status after saying why not.
int settleOptions(ImportOptions& o) {
  o.params.gravity_aligned = !o.full_pose;
  o.params.grid = o.grid_name == "fine" ? GridSpec::fine() : GridSpec::coarse();
  import::InputFormat fmt =
      o.format == "pandaset" ? import::InputFormat::kPandaSet : import::InputFormat::kOcc4d;
  if (o.format == "auto") {
    const StatusOr<import::InputFormat> detected = import::detectFormat(o.input);
    if (!detected.ok()) {
      std::cerr << "occ4d-import: " << detected.status().message << "\n";
      return 1;
    }
    fmt = *detected;
  }
  o.pandaset = fmt == import::InputFormat::kPandaSet;
  if (o.sensor_height_given)
    o.params.sensor_height = o.sensor_height;
  else if (o.pandaset)
    o.params.sensor_height = kPandaSetSensorHeight;
  if (const Status st = o.params.isValid(); !st.ok()) {
    std::cerr << "occ4d-import: invalid settings: " << st.message << "\n";
    return 2;
  }
  std::error_code ec;
  if (fs::exists(o.out_dir, ec) && !fs::is_directory(o.out_dir, ec)) {
    std::cerr << "occ4d-import: " << o.out_dir << " exists and is not a directory\n";
    return 2;
  }
  if (!o.force && fs::exists(fs::path(o.out_dir) / "dataset.json", ec)) {
    std::cerr << "occ4d-import: " << o.out_dir << " already holds a set; pass --force to overwrite it\n";
    return 2;
  }
  return 0;
}

// The input in occ4d's import format: the input itself, or a PandaSet scene converted into
// `converted` (a temporary directory, removed with it), with its source block.
struct ImportInput {
  std::unique_ptr<import::TempDir> converted;
  std::string read_root;
  nlohmann::json source_info;
};

StatusOr<ImportInput> importInput(const ImportOptions& o) {
  ImportInput r;
  r.read_root = o.input;
  if (!o.pandaset) return r;
  r.converted = std::make_unique<import::TempDir>("occ4d-import-pandaset-");
  if (r.converted->path().empty()) {
    std::ostringstream m;
    m << "cannot make a temporary directory in " << fs::temp_directory_path();
    return Status::error(m.str());
  }
  import::PandaSetOptions opt;
  opt.sensor = o.pandaset_sensor;  // its summary line is printed even with -q, as the one below
  if (const Status st = import::convertPandaSet(o.input, r.converted->path(), opt); !st.ok()) return st;
  r.read_root = r.converted->path();
  try {
    r.source_info = nlohmann::json::parse(std::ifstream(fs::path(r.read_root) / "sequence.json"))
                        .value("source", nlohmann::json::object());
  } catch (const std::exception&) {
    // readInput says what is wrong with it
  }
  return r;
}

// The input's frames (every keyframe_step-th), with a progress bar unless quiet.
StatusOr<import::InputSequence> readFrames(const std::string& read_root, const ImportOptions& o) {
  std::unique_ptr<sim::ProgressBar> read_bar;
  StatusOr<import::InputSequence> read = import::readInput(read_root, [&](size_t done, size_t total) {
    if (o.quiet) return;
    if (!read_bar) read_bar = std::make_unique<sim::ProgressBar>("occ4d-import: reading ", total);
    read_bar->update(done);
  });
  if (read_bar) read_bar->finish();
  if (!read.ok()) return read.status();
  import::InputSequence in = *std::move(read);
  if (o.keyframe_step > 1) {
    std::vector<import::InputFrame> kept;
    for (size_t k = 0; k < in.frames.size(); k += size_t(o.keyframe_step))
      kept.push_back(std::move(in.frames[k]));
    in.frames = std::move(kept);
  }
  return in;
}

// Where the grid frame's origin is, for the manifests (only when it is not the LiDAR itself, so
// sets imported with the defaults stay as they were).
std::string gridFrameText(const import::ImportParams& params) {
  if (!params.sensor_height)
    return "ego axes (x forward, y left, z up), origin at the LiDAR (T_ego_lidar translation)";
  std::ostringstream g;
  g << "ego axes (x forward, y left, z up), origin at the LiDAR's x and y, " << *params.sensor_height
    << " m above the ego origin (the road)";
  return g.str();
}

// What the windows written hold, for dataset.json and the summary.
struct WrittenWindows {
  ordered_json sequences = ordered_json::array();
  size_t present_cells = 0, present_voxels = 0;  // summed over the windows' present sweeps
};

// Writes every window as a sequence with its import block in the manifest.
StatusOr<WrittenWindows> writeWindows(const import::Importer& imp, const import::InputSequence& in,
                                      const ImportOptions& o) {
  const import::ImportParams& params = o.params;
  const int windows = imp.windowCount();
  const std::string grid_frame = gridFrameText(params);
  sim::ProgressBar bar("occ4d-import: windows", size_t(windows), !o.quiet);
  WrittenWindows r;
  for (int w = 0; w < windows; ++w) {
    const sim::SequenceData seq = imp.window(w);
    const fs::path dir = fs::path(o.out_dir) / seq.name;
    if (const Status st = sim::writeSequence(seq, dir.string()); !st.ok()) {
      bar.finish();
      return st;
    }
    const size_t present = size_t(params.history + w);
    ordered_json frames = ordered_json::array();
    for (int k = int(present) - params.history; k <= int(present) + params.future; ++k)
      frames.push_back(in.frames[size_t(k)].dir);
    ordered_json block = {{"source", fs::absolute(o.input).lexically_normal().string()},
                          {"present_input_frame", in.frames[present].dir},
                          {"input_frames", frames},
                          {"pose", params.gravity_aligned ? "gravity-aligned" : "full"},
                          {"grid_frame", grid_frame}};
    if (o.pandaset) block["format"] = "pandaset";
    if (params.sensor_height) block["sensor_height_m"] = *params.sensor_height;
    if (o.keyframe_step > 1) block["keyframe_step"] = o.keyframe_step;
    if (const Status st = addImportBlock(dir / "manifest.json", block); !st.ok()) {
      bar.finish();
      return st;
    }
    for (const sim::ObservedData& obs : seq.observed)
      if (obs.t == 0) {
        for (uint8_t b : obs.observed_mask) r.present_cells += size_t(__builtin_popcount(b));
        r.present_voxels += obs.voxels.size();
      }
    r.sequences.push_back({{"name", seq.name}, {"present_input_frame", in.frames[present].dir}});
    bar.update(size_t(w + 1));
  }
  bar.finish();
  return r;
}

// dataset.json: the settings, the import summary and the sequences.
ordered_json datasetIndex(const ImportOptions& o, const import::ImportSummary& s, int windows,
                          const nlohmann::json& source_info, const ordered_json& sequences) {
  const import::ImportParams& params = o.params;
  ordered_json index;
  index["format"] = "occ4d-import-dataset/1";
  index["source"] = fs::absolute(o.input).lexically_normal().string();
  index["count"] = windows;
  index["grid"] = o.grid_name;
  index["history"] = params.history;
  index["future"] = params.future;
  index["pose"] = params.gravity_aligned ? "gravity-aligned" : "full";
  index["observe_all"] = params.observe_all;
  if (o.pandaset) {
    index["format"] = "pandaset";
    index["pandaset"] = source_info;
  }
  if (params.sensor_height) index["sensor_height_m"] = *params.sensor_height;
  if (o.keyframe_step > 1) index["keyframe_step"] = o.keyframe_step;
  index["summary"] = {{"frames", s.frames},
                      {"points", s.points},
                      {"noise_points", s.noise_points},
                      {"points_outside_grid", s.points_outside_grid},
                      {"movable_points_outside_boxes", s.movable_points_outside_boxes},
                      {"static_points_in_movable_boxes", s.static_points_in_boxes},
                      {"object_points", s.object_points},
                      {"boxes", s.boxes},
                      {"static_class_boxes", s.static_class_boxes},
                      {"boxes_outside_grid", s.boxes_outside_grid},
                      {"instances", s.instances},
                      {"instances_without_points", s.instances_without_points}};
  index["sequences"] = sequences;
  return index;
}

void printSummary(const ImportOptions& o, const import::ImportSummary& s, const import::InputSequence& in,
                  int windows, const WrittenWindows& written, double secs) {
  const import::ImportParams& params = o.params;
  const size_t cells = size_t(params.grid.numVoxels());
  std::cout << "occ4d-import: " << s.frames << " frames (" << std::fixed << std::setprecision(3) << s.min_dt
            << "-" << s.max_dt << " s apart) -> " << windows << " sequences of h = " << params.history
            << " + present + f = " << params.future << " frames (presents "
            << in.frames[s.present_frames.front()].dir << ".." << in.frames[s.present_frames.back()].dir
            << "; the first " << params.history << " and last " << params.future
            << " frames serve only as history / future) in " << o.out_dir << ", " << o.grid_name << " grid, "
            << (params.gravity_aligned ? "gravity-aligned" : "full") << " poses, ";
  if (o.keyframe_step > 1) std::cout << "keyframe step " << o.keyframe_step << ", ";
  if (params.sensor_height)
    std::cout << "grid origin " << std::setprecision(2) << *params.sensor_height << " m above the road, ";
  std::cout << std::setprecision(1) << secs << " s\n";
  std::cout << "  points read                      " << s.points << "\n"
            << "  dropped: noise (class 0)         " << s.noise_points << " ("
            << pct(s.noise_points, s.points) << "): no voxel, no ray\n"
            << "  dropped: outside the grid        " << s.points_outside_grid << " ("
            << pct(s.points_outside_grid, s.points)
            << "): no voxel (their rays still clear the cells on the way)\n"
            << "  movable points outside any box   " << s.movable_points_outside_boxes << " ("
            << pct(s.movable_points_outside_boxes, s.points)
            << "): left out of the ground truth; observed with flow 0\n"
            << "  static points inside a box       " << s.static_points_in_boxes
            << ": kept in the static scene\n"
            << "  object points (in their box)     " << s.object_points << ", aggregated over " << s.instances
            << " movable instances\n"
            << "  boxes                            " << s.boxes << "; " << s.static_class_boxes
            << " of static classes (barrier, cone: their points are static scene), " << s.boxes_outside_grid
            << " movable ones outside the grid (left out)\n"
            << "  instances no sweep hit           " << s.instances_without_points
            << ": box-filled (inflated) only, no fine voxels\n"
            << "  per present sweep                " << std::setprecision(0)
            << double(written.present_voxels) / windows << " occupied voxels, "
            << double(written.present_cells) / windows << " observed cells (" << std::setprecision(1)
            << 100.0 * double(written.present_cells) / double(windows) / double(cells)
            << " % of the grid; the rest is unknown)\n";
}

int run(int argc, char** argv) {
  CLI::App app{kDescription};
  ImportOptions o;
  CLI::Option* height_opt = addOptions(app, o);
  CLI11_PARSE(app, argc, argv);
  o.sensor_height_given = bool(*height_opt);
  if (const int code = settleOptions(o); code != 0) return code;
  const auto t0 = std::chrono::steady_clock::now();
  StatusOr<ImportInput> input = importInput(o);  // PandaSet: converted (removed on return)
  if (!input.ok()) {
    std::cerr << "occ4d-import: " << input.status().message << "\n";
    return 1;
  }
  StatusOr<import::InputSequence> read = readFrames(input->read_root, o);
  if (!read.ok()) {
    std::cerr << "occ4d-import: " << read.status().message << "\n";
    return 1;
  }
  const import::InputSequence in = *std::move(read);
  const import::Importer imp(in, o.params);
  const int windows = imp.windowCount();
  if (windows == 0) {
    std::cerr << "occ4d-import: " << o.input << " has " << in.frames.size()
              << " frames; a window of h = " << o.params.history
              << " past, the present and f = " << o.params.future << " future frames needs "
              << o.params.history + o.params.future + 1 << " (lower --history or --future)\n";
    return 1;
  }
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) {
    std::cerr << "occ4d-import: cannot create " << o.out_dir << ": " << ec.message() << "\n";
    return 1;
  }
  StatusOr<WrittenWindows> written = writeWindows(imp, in, o);
  if (!written.ok()) {
    std::cerr << "occ4d-import: " << written.status().message << "\n";
    return 1;
  }
  const import::ImportSummary& s = imp.summary();
  std::ofstream(fs::path(o.out_dir) / "dataset.json")
      << datasetIndex(o, s, windows, input->source_info, written->sequences).dump(1) << "\n";
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  printSummary(o, s, in, windows, *written, secs);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "occ4d-import: unexpected error: " << e.what() << "\n";
    return 1;
  }
}
