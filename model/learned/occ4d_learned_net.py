"""The learned world model's network and its tensor layout (the C++ side, model/forecast/src/
learned.cpp, builds and reads the same layout; keep the two in step).

A small 2D U-Net over bird's-eye-view (BEV) grids of the coarse grid (200 x 200 columns). Input
channels, per observed frame t = -2, -1, 0 (all aligned to the present ego frame): the movable
voxels' highest probability in the column, their top and bottom layer, their mean backward flow
(x, y), and the static voxels' highest probability in three height bands; then the action as
constant planes (the ego's position at each future step in the present ego frame). Output
channels, per future step j = 1..f: a movable-occupancy logit, the backward centripetal flow
(x, y) and the movable top and bottom layer of the column. Kept to operators OpenCV 4.6's ONNX
importer runs (Conv, ConvTranspose, Relu, Resize nearest, Concat)."""

import torch
import torch.nn as nn

NX = NY = 200       # coarse grid columns
NZ = 16             # height layers
FRAMES = 3          # h + 1 observed frames (h = 2)
STEPS = 4           # f future steps
PER_FRAME = 8       # mov_p, mov_top, mov_bot, flow_x, flow_y, static bands 0..2
ACTION = 2 * STEPS  # ego x, y at each future step
IN_CH = FRAMES * PER_FRAME + ACTION
PER_STEP = 5        # mov_logit, flow_x, flow_y, mov_top, mov_bot
OUT_CH = STEPS * PER_STEP
FLOW_SCALE = 5.0    # m per unit of a flow channel
ACTION_SCALE = 10.0  # m per unit of an action channel
# static bands by layer index (z = -5 + 0.5 k): ground and below, up to 0 m, above
BANDS = ((0, 7), (7, 10), (10, NZ))
MOVABLE = (2, 3, 4, 5, 6, 7, 9, 10)


def conv(cin, cout, stride=1):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1), nn.ReLU(inplace=True))


class WorldNet(nn.Module):
    def __init__(self):
        super().__init__()
        self.e0 = conv(IN_CH, 32, 2)                      # 1/2: 100 x 100
        self.e1 = nn.Sequential(conv(32, 48, 2), conv(48, 48))  # 1/4
        # 1/8: 4 m cells; three convolutions there reach ~30 m, 2 s of a fast car's motion
        self.e2 = nn.Sequential(conv(48, 64, 2), conv(64, 64), conv(64, 64))
        self.d1 = conv(64 + 48, 48)
        self.d0 = conv(48 + 32, 24)
        self.up0 = nn.Sequential(nn.ConvTranspose2d(24, 16, 2, stride=2), nn.ReLU(inplace=True))  # 1/1
        self.head = nn.Conv2d(16 + IN_CH, OUT_CH, 1)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")

    def forward(self, x):
        x0 = self.e0(x)
        x1 = self.e1(x0)
        x2 = self.e2(x1)
        y1 = self.d1(torch.cat([self.up(x2), x1], 1))
        y0 = self.d0(torch.cat([self.up(y1), x0], 1))
        return self.head(torch.cat([self.up0(y0), x], 1))
