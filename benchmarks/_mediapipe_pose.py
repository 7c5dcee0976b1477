"""MediaPipe Pose on a movie, for bench_real.py; runs in MediaPipe's own venv.

Usage: python _mediapipe_pose.py MOVIE OUT.json

Writes ``{"width": W, "height": H, "frames": {"1": [[u, v, visibility] * 33], ...},
"world": {"1": [[x, y, z] * 33], ...}}``
with frames numbered from 1 in decode order (walkswap's movie numbering) and
image positions in pixels (u right, v down, pixel centres at integers, like
walkswap's joints2d); ``world`` holds MediaPipe's world landmarks (metres,
origin between the hips).  Frames where MediaPipe finds no person are absent.
MOVIE may also be an image-sequence pattern OpenCV reads (``frames/%04d.png``).

This file must not import walkswap: MediaPipe 0.10.5 needs numpy < 2 and
lives in a virtual environment of its own.
"""

import json
import sys

import cv2
import mediapipe as mp


def main(movie: str, out: str) -> int:
    cap = cv2.VideoCapture(movie)
    if not cap.isOpened():
        print(f"{movie}: cannot open", file=sys.stderr)
        return 2
    frames = {}
    world = {}
    width = height = 0
    # model_complexity=1 is the full landmark model bundled in the wheel
    # (complexity 2 would be downloaded at run time).
    with mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1,
                                enable_segmentation=False, min_detection_confidence=0.5,
                                min_tracking_confidence=0.5) as pose:
        number = 0
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            number += 1
            height, width = bgr.shape[:2]
            result = pose.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            if result.pose_landmarks is None:
                continue
            frames[str(number)] = [[lm.x * width - 0.5, lm.y * height - 0.5, lm.visibility]
                                   for lm in result.pose_landmarks.landmark]
            if result.pose_world_landmarks is not None:
                world[str(number)] = [[lm.x, lm.y, lm.z]
                                      for lm in result.pose_world_landmarks.landmark]
    cap.release()
    with open(out, "w") as fh:
        json.dump({"width": width, "height": height, "frames": frames, "world": world}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
