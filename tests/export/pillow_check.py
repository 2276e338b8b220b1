"""Opens an image with Pillow (Debian python3-pillow), the decoder behind most Python image
tools, and checks it whole: size, frame count and, if given, every frame's RGB bytes.

usage: pillow_check.py IMAGE WIDTH HEIGHT FRAMES [EXPECTED_RGB_FILE]
Exit 0 and "OK <format> <frames>" when it matches; exit 1 with what differs otherwise.
"""
import sys

from PIL import Image, ImageSequence


def main() -> int:
    path, width, height, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    expected = open(sys.argv[5], "rb").read() if len(sys.argv) > 5 else None
    image = Image.open(path)
    if image.size != (width, height):
        print(f"size {image.size}, expected {(width, height)}")
        return 1
    frames = [frame.convert("RGB").tobytes() for frame in ImageSequence.Iterator(image)]
    if len(frames) != count:
        print(f"{len(frames)} frames, expected {count}")
        return 1
    if expected is not None:
        size = width * height * 3
        if len(expected) != size * count:
            print(f"expected file holds {len(expected)} bytes, not {size * count}")
            return 1
        for k, frame in enumerate(frames):
            want = expected[k * size:(k + 1) * size]
            if frame != want:
                first = next(i for i in range(size) if frame[i] != want[i])
                print(f"frame {k} differs first at pixel {first // 3} (row {first // 3 // width})")
                return 1
    print(f"OK {image.format} {len(frames)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
