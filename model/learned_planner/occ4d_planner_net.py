"""The learned planner's scorer network (model/planner learned_scorer.hpp): one score per sampled
candidate from its feature row. The feature layout is defined in C++ (learnedScorerFeatures) and
written by occ4d-plan-data; this file only has to agree on its width."""

import torch
import torch.nn as nn

FEATURES = 113  # LearnedScorerLayout::kFeatures: 6 steps x 16 + 17
STEPS = 6
PER_STEP = 16


class ScorerNet(nn.Module):
    """Standardise, then a small MLP: rows of FEATURES -> one score each (higher = preferred).

    The standardisation (training-set mean and spread per feature) is part of the network, so the
    ONNX model takes the raw rows the C++ side computes."""

    def __init__(self, hidden=32, mean=None, std=None):
        super().__init__()
        self.register_buffer("mean", torch.zeros(FEATURES) if mean is None else torch.as_tensor(mean).float())
        self.register_buffer("inv_std", torch.ones(FEATURES) if std is None else 1.0 / torch.as_tensor(std).float())
        self.body = nn.Sequential(
            nn.Linear(FEATURES, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, 1))

    def forward(self, x):
        return self.body((x - self.mean) * self.inv_std)


def folded(net):
    """The same function as `net` with the standardisation folded into the first layer:
    W (x - mean) * inv_std + b = (W * inv_std) x + (b - (W * inv_std) mean). OpenCV dnn runs the
    broadcast Sub and Mul as layers of their own, which cost more than the three Gemms."""
    net = net.eval()
    first = net.body[0]
    with torch.no_grad():
        w = first.weight * net.inv_std.unsqueeze(0)
        b = first.bias - w @ net.mean
        layer = nn.Linear(first.in_features, first.out_features)
        layer.weight.copy_(w)
        layer.bias.copy_(b)
    return nn.Sequential(layer, *list(net.body)[1:]).eval()


def export_onnx(net, path):
    net = folded(net)
    dummy = torch.zeros(600, FEATURES)
    torch.onnx.export(net, dummy, path, input_names=["features"], output_names=["score"],
                      dynamic_axes={"features": {0: "candidates"}, "score": {0: "candidates"}},
                      opset_version=11, do_constant_folding=True)
