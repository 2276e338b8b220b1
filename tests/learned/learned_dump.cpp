// Test helper for test_learned.py: the C++ side of the learned forecaster on one occ4d-sim
// sequence, written as .npy so that Python can compare it with its own encoder and PyTorch.
//   occ4d-learned-dump SEQUENCE_DIR OUT_DIR [MODEL.onnx]
// writes OUT_DIR/input.npy (the network input encodeLearnedInput builds from the observed
// history), OUT_DIR/output.npy (cv::dnn's output for it) and OUT_DIR/forecast.txt (voxels per
// step of the full forecast). MODEL.onnx defaults to the compiled-in model.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "occ4d/forecast/learned.hpp"
#include "occ4d/sim/npy.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    std::cerr << "usage: occ4d-learned-dump SEQUENCE_DIR OUT_DIR [MODEL.onnx]\n";
    return 2;
  }
  StatusOr<sim::SequenceData> read = sim::readSequence(argv[1]);
  if (!read.ok()) {
    std::cerr << "occ4d-learned-dump: " << read.status().message << "\n";
    return 1;
  }
  const sim::SequenceData seq = *std::move(read);
  std::string onnx(forecast::learnedModelBytes());
  if (argc == 4) {
    std::ifstream f(argv[3], std::ios::binary);
    if (!f) {
      std::cerr << "occ4d-learned-dump: cannot read " << argv[3] << "\n";
      return 1;
    }
    std::ostringstream s;
    s << f.rdbuf();
    onnx = s.str();
  }
  auto made = forecast::LearnedForecaster::create(onnx);
  if (!made.ok()) {
    std::cerr << "occ4d-learned-dump: " << made.status().message << "\n";
    return 1;
  }
  const std::unique_ptr<forecast::LearnedForecaster> fc = std::move(made).value();
  std::vector<ObservedFrame> history;
  for (int t = -seq.history; t <= 0; ++t) history.push_back(sim::toObservedFrame(seq, t));
  std::vector<float> input, output;
  forecast::encodeLearnedInput(history, seq.ego_trajectory, input);
  fc->runNetwork(input, output);
  using L = forecast::LearnedLayout;
  fs::create_directories(argv[2]);
  auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream o(fs::path(argv[2]) / name, std::ios::binary);
    o << bytes;
    return bool(o);
  };
  bool ok =
      write("input.npy", sim::npy::toNpy(input, {size_t(L::kInChannels), size_t(L::kNx), size_t(L::kNy)})) &&
      write("output.npy", sim::npy::toNpy(output, {size_t(L::kOutChannels), size_t(L::kNx), size_t(L::kNy)}));
  ActionCondition action;
  for (const sim::EgoAction& a : seq.actions) action.trajectory.push_back(a.delta);
  forecast::ForecastResult r;
  const forecast::Status st =
      fc->forecast(history, action, forecast::Horizon{uint32_t(L::kSteps), 0.5}, seq.grid, r);
  if (!st.ok()) {
    std::cerr << "occ4d-learned-dump: " << st.message << "\n";
    return 1;
  }
  std::ostringstream txt;
  for (const auto& s : r.frame.steps) txt << s.j << " " << s.occupancy.voxels.size() << "\n";
  ok = ok && write("forecast.txt", txt.str());
  if (!ok) {
    std::cerr << "occ4d-learned-dump: cannot write into " << argv[2] << "\n";
    return 1;
  }
  return 0;
}
