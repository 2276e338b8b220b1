#pragma once
// The learned world model (docs/LEARNED.md): a small convolutional network trained in PyTorch on
// occ4d-sim sequences (model/learned/), exported to ONNX and run on the CPU by OpenCV's dnn
// module. Pre-processing (observed voxels -> bird's-eye tensors aligned to the present ego frame)
// and post-processing (tensors -> voxels with class, probability and backward centripetal flow)
// are here; the tensor layout is model/learned/occ4d_learned_net.py's.
//
// Pure like the rest of model/: the network comes in as ONNX bytes. The model trained with the
// repository is compiled into the library (learnedModelBytes()), so makeForecaster("learned")
// needs no file; a server that is given another model file reads it and calls
// LearnedForecaster::create (see server/core config key `learned_model`).

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "occ4d/forecast/ego_motion.hpp"
#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/kinematic.hpp"

namespace occ4d::forecast {

/// The tensor layout the network was trained with (occ4d_learned_net.py).
struct LearnedLayout {
  static constexpr int kNx = 200, kNy = 200, kNz = 16;  ///< GridSpec::coarse()
  static constexpr int kFrames = 3;                     ///< h + 1 observed frames
  static constexpr int kSteps = 4;                      ///< f future steps at kDt
  static constexpr double kDt = 0.5;
  static constexpr int kPerFrame = 8;         ///< mov_p, mov_top, mov_bot, flow x, flow y, 3 static bands
  static constexpr int kAction = 2 * kSteps;  ///< ego x, y at each future step (present frame)
  static constexpr int kInChannels = kFrames * kPerFrame + kAction;
  static constexpr int kPerStep = 5;  ///< movable logit, flow x, flow y, movable top, bottom
  static constexpr int kOutChannels = kSteps * kPerStep;
  static constexpr float kFlowScale = 5.0f;     ///< m per unit of a flow channel
  static constexpr float kActionScale = 10.0f;  ///< m per unit of an action channel
  /// Static height bands by layer index: [0, 7), [7, 10), [10, 16).
  static constexpr int kBandEnd[3] = {7, 10, 16};
};

struct LearnedParams {
  EgoMotionParams ego;
  /// The network's movable logit minus this is the logit of the probability voxels carry. The
  /// training weighs movable columns by pos_weight 10 in the cross-entropy, whose minimum sits at
  /// the calibrated logit + ln 10: without the correction a column the network gives 1 chance in
  /// 11 scores as p = 0.5 and the forecast over-predicts (MODEL_CARD.md). 0 = the raw output.
  float logit_offset = 2.302585f;  // ln 10
  /// A column becomes movable occupancy at a future step when its (corrected) probability is at
  /// least this; voxels carry that probability (consumers threshold again, e.g. at 0.5).
  float emit_threshold = 0.3f;
  /// Each future movable column's flow is pointed at the previous step's movable column nearest
  /// where the network's flow points, within this many columns (0 = the network's flow as it is),
  /// so that instances formed from the flow keep their id from step to step (VPQ_f). 3 since
  /// 2026-12-24 (2 before): VPQ_f up on the selection seed and both its copies, for `learned`
  /// and `learned-net`, the IoUs level or up; larger radii trade inflated IoU for VPQ_f.
  int link_radius = 3;
  /// Kinematic fallback: the kinematic forecaster's (default KinematicParams) movable voxels are
  /// added at step j where the network emits no movable column within this many columns (0 = the
  /// network alone, the forecaster registered as `learned-net`).
  int fallback_radius = 3;
  /// With the fallback: the kinematic forecaster's movable voxels that stay in a cell observed
  /// movable at the present (stationary objects: parked cars) are added even near the network's
  /// columns, and a movable voxel the network lists there gets at least their probability. The
  /// network's (calibrated) probability of a parked object fades with the horizon; the
  /// kinematic forecaster's does not.
  bool persist_stationary = true;
  /// With the fallback: the union of both forecasts' movers. The kinematic forecaster's movable
  /// voxels are added in every cell the step does not list yet, also near the network's columns,
  /// and a movable voxel the network lists where it has one gets at least its probability. The
  /// network places a mover it recognises a little off where its observed flow moves it (on the
  /// real sequence it covered 43 / 36 % of the moving objects' true columns at steps 1 / 2, the
  /// kinematic forecaster 49 / 46 %) and completes what the kinematic forecaster cannot see:
  /// together they beat either (MODEL_CARD.md, "Fourth pass"). false: only away from the network's
  /// columns (and the stationary voxels, with persist_stationary), as before 2026-12-24.
  bool union_kinematic = true;
  /// With the fallback: step 0 is the kinematic forecaster's present (what is observed now plus
  /// the tracked movers it carries through a frame that missed them) instead of the observation
  /// repeated, so that both forecasters start from the same present.
  bool present_from_kinematic = true;
  /// Layers of a predicted movable column: those of the present object it comes from (the
  /// lowest to the highest layer observed over the 8-connected group of present movable columns
  /// nearest to where its flow, followed back, says it was), where that object's nearest column
  /// is within height_radius columns (4-connected steps); the network's top / bottom outputs
  /// elsewhere, or everywhere when object_heights is false. The network learned the simulator's
  /// objects, which all stand on one ground plane; real ones do not (MODEL_CARD.md).
  bool object_heights = true;
  int height_radius = 6;
  /// Threads OpenCV may use for one forward pass (the server runs one forecast at a time).
  int threads = 1;
};

/// What `learned-net` runs: the default parameters without the kinematic fallback (the network
/// alone). The one definition the built-in registry and registerLearnedModel share.
LearnedParams learnedNetParams();

/// The network's input for a request: (kInChannels, kNx, kNy) floats, C order. `history` as for
/// Forecaster::forecast (older frames are aligned to the present ego frame through their poses;
/// fewer than kFrames frames repeat the oldest); `ego_xy` the ego position at j = 1..kSteps in
/// the present ego frame. Exposed for the parity test against the Python encoder.
void encodeLearnedInput(const std::vector<ObservedFrame>& history, const std::vector<Eigen::Vector2d>& ego_xy,
                        std::vector<float>& input);

class LearnedForecaster final : public Forecaster {
 public:
  /// Parses `onnx` (the bytes of an ONNX file) and runs it once on an empty input to check its
  /// output shape. The forecaster, or why the bytes are not a model it can run.
  static StatusOr<std::unique_ptr<LearnedForecaster>> create(const std::string& onnx,
                                                             LearnedParams params = {});
  ~LearnedForecaster() override;

  /// "learned", or "learned-net" without the kinematic fallback.
  std::string_view name() const override { return params_.fallback_radius > 0 ? "learned" : "learned-net"; }
  /// Needs the output grid to be GridSpec::coarse() and horizon.dt = 0.5 s (what the network was
  /// trained on); a Status naming the mismatch otherwise. Steps past kSteps (up to 2 kSteps)
  /// move step kSteps's objects on at the velocity their mean flow says (the network does not
  /// predict them).
  Status forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                  const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const override;

  /// One forward pass: `input` as encodeLearnedInput's, `output` (kOutChannels, kNx, kNy).
  /// Serialised by a mutex (cv::dnn::Net is not re-entrant).
  void runNetwork(const std::vector<float>& input, std::vector<float>& output) const;

 private:
  struct Network;  // the cv::dnn::Net, kept out of this header
  LearnedForecaster(std::unique_ptr<Network> net, LearnedParams params);
  std::unique_ptr<Network> net_;
  LearnedParams params_;
  KinematicForecaster fallback_;
  mutable std::mutex mutex_;
};

/// The ONNX bytes of the model trained with the repository (model/learned/learned.onnx,
/// compiled in).
std::string_view learnedModelBytes();

/// LearnedForecaster::create(onnx, params), handed out as a Forecaster (what a forecaster
/// registry's factory returns).
StatusOr<std::unique_ptr<Forecaster>> makeLearnedForecaster(const std::string& onnx,
                                                            LearnedParams params = {});

/// Makes `onnx` (the bytes of a model with LearnedLayout's tensors, e.g. one train.py wrote) the
/// model of the forecasters "learned" and "learned-net" (makeForecaster) in place of the
/// built-in one, once LearnedForecaster::create has parsed and run it; otherwise why not, and
/// nothing changes. model/ reads no files: the server's `learned_model` key and the eval tools'
/// --learned-model read the file and hand its bytes here.
Status registerLearnedModel(std::string onnx);

/// makeLearnedForecaster(learnedModelBytes(), params); what the factory's "learned"
/// (default params) and "learned-net" (learnedNetParams()) build.
StatusOr<std::unique_ptr<Forecaster>> makeBuiltInLearnedForecaster(LearnedParams params = {});

}  // namespace occ4d::forecast
