"""Draw a Rerun recording with the real viewer, headless, into a PNG.

    python scripts/screenshot_recording.py runs/<name>/recording.rrd shot.png
        [--size 1600x900] [--timeline step] [--time K] [--settle 3] [--tabs J,H]

Starts ``rerun --headless --renderer vulkan`` on a free port, opens the
recording through :class:`rerun.experimental.ViewerClient`, waits until the
viewer has loaded it, selects a timeline (``step`` by default) and moves its
cursor to ``--time`` (by default the middle of the timeline), pauses playback, waits ``--settle``
seconds for the views to fetch their data, and saves the picture. ``--tabs J,H``
opens the default blueprint on joint tab J (0 q, 1 error, 2 torque) and
heat-map tab H (0 combined, 1 per joint, 2 saturation) instead.

Needs a Vulkan driver; without a GPU Mesa's software rasterizer does
(Debian/Ubuntu: ``apt-get install mesa-vulkan-drivers``). ``rerun
--screenshot-to`` alone is not enough in rerun 0.41: it shoots before the
viewer has loaded a recording of a few MB (the picture shows "Failed to
load" or empty views).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from itnn_mujoco.training.recording.viewer import rerun_executable

VULKAN_HINT = (
    "no Vulkan driver found: the viewer draws with Vulkan; without a GPU install Mesa's "
    "software one (Debian/Ubuntu: apt-get install mesa-vulkan-drivers)"
)

_ICD_DIRS = ("/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d", "/usr/share/vulkan/icd.d")


def vulkan_drivers(environ: dict[str, str] | None = None) -> list[str]:
    """The Vulkan driver manifests (ICD files) the Vulkan loader would find.

    ``VK_DRIVER_FILES`` / ``VK_ICD_FILENAMES`` (a path list) replace the
    search; otherwise the standard folders and ``$XDG_DATA_DIRS/vulkan/icd.d``.
    """
    env = os.environ if environ is None else environ
    listed = env.get("VK_DRIVER_FILES") or env.get("VK_ICD_FILENAMES")
    if listed:
        return [p for p in listed.split(os.pathsep) if p and Path(p).exists()]
    dirs = list(_ICD_DIRS)
    dirs += [f"{d}/vulkan/icd.d" for d in env.get("XDG_DATA_DIRS", "").split(os.pathsep) if d]
    found = []
    for d in dirs:
        folder = Path(d)
        if folder.is_dir():
            found += sorted(str(p) for p in folder.glob("*.json"))
    return found


def _viewer_failure(code: int, log: str) -> str:
    """One message for a viewer that exited: the driver hint when Vulkan is what failed."""
    text = log.lower()
    if any(w in text for w in ("vulkan", "no suitable adapter", "adapter", "wgpu")):
        return f"the viewer exited with {code}: {VULKAN_HINT}"
    last = [ln for ln in log.strip().splitlines() if ln.strip()][-3:]
    return f"the viewer exited with {code}: " + " | ".join(last)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(viewer: subprocess.Popen[bytes]) -> None:
    """Stop the viewer and anything it started (its own process group)."""
    if viewer.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(viewer.pid, sig)
        except ProcessLookupError:
            return
        try:
            viewer.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def screenshot(
    recording: Path,
    out: Path,
    *,
    size: str = "1600x900",
    timeline: str = "step",
    at: int | None = None,
    settle: float = 3.0,
    timeout: float = 60.0,
    tabs: tuple[int, int] | None = None,
) -> list[str]:
    """Save a picture of ``recording`` to ``out``; returns the views' problem reports."""
    from rerun.experimental import ViewerClient

    if not vulkan_drivers():
        raise SystemExit(f"screenshot_recording: {VULKAN_HINT}")
    port = _free_port()
    cmd = [rerun_executable(), "--headless", "--renderer", "vulkan", "--window-size", size]
    cmd += ["--port", str(port), "--hide-welcome-screen"]
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))
    log = tempfile.TemporaryFile()  # the viewer's messages, shown if it fails
    viewer = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=log, env=env, start_new_session=True
    )
    try:
        deadline = time.monotonic() + timeout
        client = None
        while client is None:
            if viewer.poll() is not None:
                log.seek(0)
                err = log.read().decode(errors="replace")
                raise SystemExit(f"screenshot_recording: {_viewer_failure(viewer.returncode, err)}")
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:
                client = None
                if time.monotonic() > deadline:
                    raise SystemExit("the viewer did not answer") from None
                time.sleep(0.2)
        if tabs is not None:  # a copy of the recording whose blueprint shows other tabs
            recording = _with_tabs(recording, tabs, Path(tempfile.mkdtemp()))
        client.open(str(recording.resolve()))
        loaded_at = None  # a recording's timelines may show up just after its load ends
        while True:
            state = client.get_state()
            rec = next(iter(state.recordings), None)
            if state.loading or rec is None:
                loaded_at = None
            elif rec.timelines or (loaded_at and time.monotonic() - loaded_at > 2.0):
                break
            else:
                loaded_at = loaded_at or time.monotonic()
            if time.monotonic() > deadline:
                raise SystemExit(f"{recording}: still loading after {timeout} s")
            time.sleep(0.25)
        timelines = {t.name: t for t in rec.timelines}
        if timeline in timelines:
            t = timelines[timeline]
            k = at if at is not None else ((t.start or 0) + (t.end or 0)) // 2
            if t.time_type == "sequence":
                client.set_time(timeline, sequence=int(k), play_state="paused")
            else:  # duration or timestamp, in ns
                client.set_time(timeline, duration=float(k) * 1e-9, play_state="paused")
        elif at is not None:
            raise SystemExit(
                f"{recording}: no timeline {timeline!r}: expected one of {list(timelines)}"
            )
        time.sleep(settle)
        client.save_screenshot(str(out.resolve()))
        reports = [
            f"{v.name}: {r.severity}: {r.summary}"
            for v in client.get_state().views
            for r in v.reports
        ]
        return reports
    finally:
        _stop(viewer)
        log.close()


def _with_tabs(recording: Path, tabs: tuple[int, int], folder: Path) -> Path:
    """A copy of ``recording`` whose default blueprint opens other tabs."""
    import warnings

    import rerun as rr
    from rerun.chunk import RrdReader

    from itnn_mujoco.training.recording import default_blueprint

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(recording)
        entry = reader.recordings()[0]
        chunks = list(reader.stream(store=entry))
    joints: list[str] = []
    for c in chunks:
        parts = c.entity_path.strip("/").split("/")
        if parts[:2] == ["trial", "q"] and len(parts) == 4 and parts[2] not in joints:
            joints.append(parts[2])
    out = folder / recording.name
    rec = rr.RecordingStream("itnn_mujoco", recording_id=entry.recording_id, send_properties=False)
    rec.save(out)
    rec.send_chunks(chunks)
    bp = default_blueprint(joints, active_joint_tab=tabs[0], active_heatmap_tab=tabs[1])
    rec.send_blueprint(bp, make_active=True, make_default=True)
    rec.disconnect()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", default="1600x900", help="window size in points, WxH")
    ap.add_argument("--timeline", default="step", help="timeline to show (step, iteration)")
    ap.add_argument("--time", type=int, default=None, help="cursor position on the timeline")
    ap.add_argument("--settle", type=float, default=3.0, help="seconds to wait before the shot")
    ap.add_argument("--tabs", help="J,H: joint tab and heat-map tab to show")
    args = ap.parse_args()
    if not args.recording.is_file():
        raise SystemExit(f"screenshot_recording: {args.recording}: no such file")
    t0 = time.perf_counter()
    reports = screenshot(
        args.recording,
        args.out,
        size=args.size,
        timeline=args.timeline,
        at=args.time,
        settle=args.settle,
        tabs=tuple(int(v) for v in args.tabs.split(",")) if args.tabs else None,  # type: ignore[arg-type]
    )
    for line in reports:
        print("view report:", line)
    print(f"{args.out}: written in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
