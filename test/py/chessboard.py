"""Chessboard frames of a camera with known intrinsics and lens distortion, for the camera
calibration's tests (docs/calibration.md).

The project's camera model (lib/vision) is a pinhole without distortion, so it cannot draw
the frames a real lens gives. These are drawn the other way round from the way calibrateCamera
models them: every pixel's ray is found by undistorting the pixel (OpenCV's iterative inverse
of the distortion), met with the board's plane, and coloured by the square it lands on, four
samples a pixel. A calibration that recovers the camera from them has solved the forward
problem from images alone."""
import cv2
import numpy as np


def board_colour(u, v, cols, rows, square):
    """Grey level at board coordinates (metres from the first inner corner): the squares of a
    board of (cols + 1) x (rows + 1), a white margin of one square around it, a grey table."""
    i = np.floor(u / square) + 1
    j = np.floor(v / square) + 1
    inside = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows)
    margin = (i >= -1) & (i <= cols + 1) & (j >= -1) & (j <= rows + 1)
    black = ((i + j) % 2 == 0) & inside
    out = np.full(u.shape, 110.0)
    out[margin] = 235.0
    out[black] = 25.0
    return out


class Camera:
    """A camera of intrinsics K and distortion dist (OpenCV's k1 k2 p1 p2 k3) with frames of
    size (width, height): each pixel's four sample rays are found once, by undistorting them,
    and serve every frame."""

    def __init__(self, K, dist, size):
        self.size = size
        width, height = size
        ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
        self.rays = []
        for dx, dy in ((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)):
            # pixel (x, y) covers [x - 0.5, x + 0.5): its samples at the quarter points
            pts = np.stack([xs.ravel() + dx - 0.5, ys.ravel() + dy - 0.5], axis=-1).reshape(-1, 1, 2)
            norm = cv2.undistortPointsIter(pts, np.asarray(K, float), np.asarray(dist, float), None, None,
                                           (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10))
            norm = norm.reshape(-1, 2)
            self.rays.append(np.concatenate([norm, np.ones((len(norm), 1))], axis=1))

    def render(self, rvec, tvec, cols, rows, square, noise=1.5, seed=0):
        """A grey frame of the board posed by rvec, tvec (the board's frame into the camera's,
        as calibrateCamera reports it)."""
        width, height = self.size
        R, _ = cv2.Rodrigues(np.asarray(rvec, float))
        t = np.asarray(tvec, float).reshape(3)
        n = R[:, 2]
        total = np.zeros(width * height)
        for d in self.rays:
            s = (n @ t) / (d @ n)
            on_board = (s[:, None] * d - t) @ R  # R^T (X - t), as rows
            total += board_colour(on_board[:, 0], on_board[:, 1], cols, rows, square)
        img = (total / len(self.rays)).reshape(height, width)
        img += np.random.default_rng(seed).normal(0, noise, img.shape)
        return np.clip(img, 0, 255).astype(np.uint8)


def poses(n, cols, rows, square, seed=1):
    """n varied poses of the board 0.4 to 0.6 m in front of the camera, turned up to 35
    degrees, their centres spread over the image (a grid of 3 x 3 places and the centre), as a
    team moves the board into every part of the picture: a lens's distortion is largest in the
    corners, and a calibration sees only where the board went."""
    rng = np.random.default_rng(seed)
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0])
    places = [(x, y) for y in (-0.26, 0, 0.26) for x in (-0.38, 0, 0.38)] + [(0, 0)]
    out = []
    for k in range(n):
        ax, ay = rng.uniform(-0.6, 0.6, 2)
        az = rng.uniform(-0.3, 0.3)
        R, _ = cv2.Rodrigues(np.array([ax, ay, az]))
        distance = rng.uniform(0.4, 0.6)
        x, y = places[k % len(places)]
        t = np.array([x * distance, y * distance, distance]) - R @ centre
        rvec, _ = cv2.Rodrigues(R)
        out.append((rvec.ravel(), t))
    return out
