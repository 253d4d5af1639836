"""Tracking evaluation (`frog eval` kind `tracking`): hand-computed MOT metrics, ignore regions,
missing frames, attribute errors, the CLI, and cross-checks against py-motmetrics and
TrackEval's own MOTChallenge reader on TUD-Campus; the HOG + SORT peer there."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.errors import ConfigError, DataError
from frogcli.evaluation import kinds as _kinds  # noqa: F401  (registers them)
from frogcli.evaluation.datasets import EvalOptions, recognise_kind
from frogcli.evaluation.mot import read_mot, write_mot
from frogcli.evaluation.tracking import (
    box_iou,
    clear_frames,
    evaluate_run,
    evaluate_tracking,
    find_sequence,
    prepare_sequence,
    read_run,
    trackeval_metrics,
)
from tests.cli_helpers import assert_one_line_error, run

REPO = Path(__file__).resolve().parents[1]
A, B, C, D = [0, 0, 10, 20], [100, 0, 10, 20], [200, 0, 10, 20], [300, 0, 10, 20]


def _peers():
    spec = importlib.util.spec_from_file_location("bench_peers", REPO / "bench" / "peers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_peers"] = module
    spec.loader.exec_module(module)
    return module


def _lines(rows) -> str:
    return "".join(",".join(str(v) for v in row) + "\n" for row in rows)


def make_sequence(root: Path, gt_rows, frames_with_image, people=None, size=(400, 100)) -> Path:
    """A generated-style sequence: left/NNNNNN.png (tiny), gt/gt.txt, seqinfo.ini."""
    (root / "left").mkdir(parents=True)
    (root / "gt").mkdir()
    image = np.zeros((8, 8, 3), np.uint8)
    for f in frames_with_image:
        cv2.imwrite(str(root / "left" / f"{f:06d}.png"), image)
    (root / "gt" / "gt.txt").write_text(_lines(gt_rows))
    length = max([r[0] for r in gt_rows] + list(frames_with_image))
    (root / "seqinfo.ini").write_text(
        f"[Sequence]\nname={root.name}\nimDir=left\nframeRate=10\nseqLength={length}\n"
        f"imWidth={size[0]}\nimHeight={size[1]}\nimExt=.png\n")
    if people is not None:
        (root / "gt" / "people.jsonl").write_text(
            "".join(json.dumps({"frame": f, "people": p}) + "\n" for f, p in people))
    return root


def make_run(out: Path, track_rows, frame_numbers, tracks_json=None, fps=9.5) -> Path:
    """A frog run output: tracks.txt, run.json, detections.jsonl."""
    out.mkdir(parents=True)
    (out / "tracks.txt").write_text(_lines([(*r, 1, -1, -1, -1) for r in track_rows]))
    (out / "run.json").write_text(json.dumps({"frames": len(frame_numbers), "fps": fps}))
    tracks_json = tracks_json or {}
    with open(out / "detections.jsonl", "w") as fh:
        for i, f in enumerate(frame_numbers):
            fh.write(json.dumps({"frame": i, "frame_number": f, "tracks": tracks_json.get(f, []),
                                 "detections": []}) + "\n")
    return out


def gt_row(frame, ident, box, conf=1, cls=1, vis=1.0):
    return (frame, ident, *box, conf, cls, vis)


def metrics_of(tmp_path: Path, gt_rows, track_rows):
    (tmp_path / "gt.txt").write_text(_lines(gt_rows))
    (tmp_path / "tracks.txt").write_text(_lines([(*r, 1, -1, -1, -1) for r in track_rows]))
    gt, tracks = read_mot(tmp_path / "gt.txt"), read_mot(tmp_path / "tracks.txt")
    frames = sorted(set(gt.frames.tolist()) | set(tracks.frames.tolist()))
    prepared = prepare_sequence(gt, tracks, frames)
    return prepared, trackeval_metrics(prepared)


# Two people, 4 frames, far apart (IoU 1 or 0 only). Track 10 follows person 1 throughout;
# person 2 is track 20 in frames 1-2, track 30 in frame 3 (an ID switch) and missed in
# frame 4; track 40 is a false positive in frame 2.
TINY_GT = [gt_row(f, 1, A) for f in range(1, 5)] + [gt_row(f, 2, B) for f in range(1, 5)]
TINY_TRACKS = ([(f, 10, *A) for f in range(1, 5)] + [(1, 20, *B), (2, 20, *B), (3, 30, *B),
                                                      (2, 40, *C)])


def test_tiny_sequence_by_hand(tmp_path: Path) -> None:
    prepared, res = metrics_of(tmp_path, TINY_GT, TINY_TRACKS)
    c, i, h = res["CLEAR"], res["Identity"], res["HOTA"]
    # TP 7 (4 + 2 + 1), FN 1 (person 2, frame 4), FP 1 (track 40), IDSW 1 (20 -> 30).
    assert (c["CLR_TP"], c["CLR_FN"], c["CLR_FP"], c["IDSW"]) == (7, 1, 1, 1)
    assert c["MOTA"] == pytest.approx((7 - 1 - 1) / 8)
    assert c["MOTP"] == pytest.approx(1.0)
    assert c["CLR_Pr"] == pytest.approx(7 / 8) and c["CLR_Re"] == pytest.approx(7 / 8)
    assert (c["MT"], c["PT"], c["ML"]) == (1, 1, 0)  # person 2 tracked 3/4 < 0.8
    # IDF1: person 1 <-> 10 (4 frames), person 2 <-> 20 (2): IDTP 6 of 8 gt, 8 tracker boxes.
    assert (i["IDTP"], i["IDFN"], i["IDFP"]) == (6, 2, 2)
    assert i["IDF1"] == pytest.approx(2 * 6 / (2 * 6 + 2 + 2))
    # HOTA at every alpha: DetA = 7 / (7 + 1 + 1); AssA over the 7 TPs: (1, 10) four times
    # 4 / 4, (2, 20) twice 2 / (4 + 2 - 2), (2, 30) once 1 / (4 + 1 - 1).
    det_a, ass_a = 7 / 9, (4 * 1 + 2 * 0.5 + 0.25) / 7
    np.testing.assert_allclose(h["DetA"], det_a)
    np.testing.assert_allclose(h["AssA"], ass_a)
    np.testing.assert_allclose(h["HOTA"], np.sqrt(det_a * ass_a))
    per_frame = clear_frames(prepared)
    assert per_frame.tp.tolist() == [2, 2, 2, 1]
    assert per_frame.fp.tolist() == [0, 1, 0, 0]
    assert per_frame.fn.tolist() == [0, 0, 0, 1]
    assert per_frame.idsw.tolist() == [0, 0, 1, 0]
    assert (2, 2, 20, 1.0) in per_frame.matches and (3, 2, 30, 1.0) in per_frame.matches


def test_perfect_tracker_scores_one(tmp_path: Path) -> None:
    tracks = [(r[0], r[1] + 100, *r[2:6]) for r in TINY_GT]
    _, res = metrics_of(tmp_path, TINY_GT, tracks)
    assert res["CLEAR"]["MOTA"] == 1.0 and res["Identity"]["IDF1"] == 1.0
    np.testing.assert_allclose(res["HOTA"]["HOTA"], 1.0)


def test_one_id_swap(tmp_path: Path) -> None:
    # Tracks 7 and 8 swap people after frame 2: both people switch once (2 IDSW), each track
    # is right for 2 of its 4 frames.
    tracks = ([(f, 7, *A) for f in (1, 2)] + [(f, 7, *B) for f in (3, 4)]
              + [(f, 8, *B) for f in (1, 2)] + [(f, 8, *A) for f in (3, 4)])
    _, res = metrics_of(tmp_path, TINY_GT, tracks)
    c, i = res["CLEAR"], res["Identity"]
    assert (c["CLR_TP"], c["CLR_FP"], c["CLR_FN"], c["IDSW"]) == (8, 0, 0, 2)
    assert c["MOTA"] == pytest.approx((8 - 2) / 8)
    assert (i["IDTP"], i["IDFP"], i["IDFN"]) == (4, 4, 4)
    assert i["IDF1"] == pytest.approx(0.5)
    # Association: each of the 8 TPs in a (person, track) pair of 2 matches out of 4 + 4 - 2.
    np.testing.assert_allclose(res["HOTA"]["AssA"], 2 / 6)


def test_ignore_regions(tmp_path: Path) -> None:
    gt = [gt_row(1, 1, A),
          gt_row(1, 2, B, conf=0),            # ignore region (generated: nearly hidden)
          gt_row(1, 3, C, conf=1, cls=7),     # static person (MOT16/17 distractor)
          gt_row(1, 4, D, conf=1, cls=3)]     # a car: dropped, absorbs nothing
    shifted = [B[0] + 6, 0, 10, 20]           # IoU 4/16 = 0.25 with the ignore region
    tracks = [(1, 1, *A), (1, 2, *B), (1, 3, *C), (1, 4, *D), (1, 5, *shifted)]
    prepared, res = metrics_of(tmp_path, gt, tracks)
    assert box_iou(np.array([B]), np.array([shifted]))[0, 0] == pytest.approx(0.25)
    assert prepared.ignored_gt.tolist() == [3]
    assert prepared.ignored_tracks.tolist() == [2]   # the boxes on B and C
    c = res["CLEAR"]
    # TP: person 1; FP: the car's box and the shifted box (IoU < 0.5 with the region).
    assert (c["CLR_TP"], c["CLR_FP"], c["CLR_FN"]) == (1, 2, 0)


def test_reader_tolerates_mot15_and_counts_skips(tmp_path: Path) -> None:
    path = tmp_path / "gt.txt"
    path.write_text("1,1,-5,10,20,40,-1\n"           # MOT15: 7 columns, box past the border
                    "\n# a comment\n"
                    "2, 1, 3.5, 10, 20, 40, -1, -1, -1, -1\n"
                    "2,2,3,4,0,10,-1\n"              # no width: skipped
                    "3,1,1,2,3,4\n")                 # 6 columns
    mot = read_mot(path)
    assert mot.frames.tolist() == [1, 2, 3] and mot.skipped == 1
    assert mot.boxes[0].tolist() == [-5, 10, 20, 40] and mot.boxes[1, 0] == 3.5
    assert mot.conf.tolist() == [-1, -1, 1] and mot.classes.tolist() == [-1, -1, -1]
    write_mot(tmp_path / "out.txt", [(2, 5, 1.0, 2.0, 3.0, 4.0, 0.5), (1, 9, 0, 0, 1, 1, 1)])
    again = read_mot(tmp_path / "out.txt")
    assert again.frames.tolist() == [1, 2] and again.ids.tolist() == [9, 5]
    np.testing.assert_allclose(again.boxes[1], [1, 2, 3, 4])
    for text, fragment in (("1,2,3,4,5\n", "line 1: 5 columns"),
                           ("1,1,1,1,1,1\n1,1,a,1,1,1\n", "line 2"),
                           ("1.5,1,1,1,1,1\n", "must be integers"),
                           ("1,1,1,1,1,1\n1,1,5,5,5,5\n", "id 1 occurs twice in frame 1")):
        path.write_text(text)
        with pytest.raises(DataError, match=fragment):
            read_mot(path)


def test_missing_image_frame_counts_from_file_names(tmp_path: Path) -> None:
    # The ground truth annotates frames 1-5; image 3 is missing. The run saw images 1, 2, 4,
    # 5 and named them by their file names; a position-based reader would pair image 4 with
    # frame 3 and find nothing right after it.
    boxes = {1: [0, 0, 10, 20], 2: [5, 0, 10, 20], 3: [10, 0, 10, 20], 4: [15, 0, 10, 20],
             5: [20, 0, 10, 20]}
    gt = [gt_row(f, 1, b) for f, b in boxes.items()]
    seq = make_sequence(tmp_path / "seq", gt, [1, 2, 4, 5])
    out = make_run(tmp_path / "out", [(f, 3, *boxes[f]) for f in (1, 2, 4, 5)], [1, 2, 4, 5])
    s = evaluate_run(find_sequence(seq), read_run(out)).summary
    assert (s["frames"], s["tp"], s["fn"], s["fp"], s["id_switches"]) == (5, 4, 1, 0, 0)
    assert s["mota"] == pytest.approx(0.8)
    assert s["gt_frames_without_image"] == 1 and s["fn_without_image"] == 1


def test_orientation_and_ground_errors(tmp_path: Path) -> None:
    gt = [gt_row(1, 1, A), gt_row(2, 1, A), gt_row(1, 2, B), gt_row(2, 2, B)]
    people = [(1, [{"id": 1, "ground": [1.0, 10.0], "orientation_deg": 350.0},
                   {"id": 2, "ground": [-2.0, 8.0], "orientation_deg": 90.0}]),
              (2, [{"id": 1, "ground": [0.0, 5.0], "orientation_deg": None},
                   {"id": 2, "ground": [-2.0, 8.0], "orientation_deg": 90.0}])]
    seq = make_sequence(tmp_path / "seq", gt, [1, 2], people)
    track = {"window": [0, 0, 1, 2], "probability": 0.9}
    tracks_json = {
        1: [{"id": 5, "box": A, **track, "ground": [1.5, 10.0], "ground_stereo": [1.0, 11.0],
             "orientation_deg": 10.0}],
        2: [{"id": 5, "box": A, **track, "ground": [0.0, 5.5], "ground_stereo": None,
             "orientation_deg": 200.0}],
    }
    # Track 6 on person 2 is in tracks.txt but missing from detections.jsonl: counted.
    out = make_run(tmp_path / "out", [(1, 5, *A), (2, 5, *A), (1, 6, *B)], [1, 2], tracks_json)
    s = evaluate_run(find_sequence(seq), read_run(out)).summary
    # Orientation: |10 - 350| circular = 20 deg; frame 2's person has none.
    assert s["orientation_mae_deg"] == pytest.approx(20.0) and s["orientation_pairs"] == 1
    # Ground: 0.5 / 10 and 0.5 / 5; stereo: 1 / 10 in frame 1 only.
    assert s["ground_error_rel"] == pytest.approx((0.05 + 0.1) / 2) and s["ground_pairs"] == 2
    assert s["ground_error_rel_stereo"] == pytest.approx(0.1)
    assert s["matches_missing_in_detections"] == 1
    assert s["fps"] == 9.5


def _tiny_cli_case(tmp_path: Path) -> tuple[Path, Path]:
    seq = make_sequence(tmp_path / "seq", TINY_GT, [1, 2, 3, 4])
    out = make_run(tmp_path / "out", TINY_TRACKS, [1, 2, 3, 4])
    return seq, out


def test_cli_json_and_reports(tmp_path: Path) -> None:
    seq, out = _tiny_cli_case(tmp_path)
    assert recognise_kind(seq).name == "tracking"
    result = run("eval", "--dataset", seq, "--run", out, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    required = {"frames", "hota", "mota", "motp", "idf1", "id_switches", "precision", "recall",
                "orientation_mae_deg", "ground_error_rel", "fps"}
    assert required <= set(summary)
    assert summary["mota"] == pytest.approx(0.625) and summary["idf1"] == pytest.approx(0.75)
    assert summary["orientation_mae_deg"] is None and summary["frames"] == 4
    report = tmp_path / "report"
    result = run("eval", "--dataset", seq, "--run", out, "-o", report)
    assert result.exit_code == 0, result.output
    assert "MOTA" in result.stdout
    names = {p.name for p in report.iterdir()}
    assert names == {"metrics.json", "per-frame.csv", "matches.csv", "per-frame.png",
                     "hota-alpha.png"}
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics["id_switches"] == 1 and len(metrics["hota_alpha"]["HOTA"]) == 19
    csv_lines = (report / "per-frame.csv").read_text().splitlines()
    assert csv_lines[0].startswith("frame,gt,tracks,tp,fp,fn,id_switches")
    assert csv_lines[3].split(",")[:7] == ["3", "2", "2", "2", "0", "0", "1"]
    refused = run("eval", "--dataset", seq, "--run", out, "-o", report)
    assert_one_line_error(refused, "--force")
    assert run("eval", "--dataset", seq, "--run", out, "-o", report, "--force").exit_code == 0


def test_cli_one_line_errors(tmp_path: Path) -> None:
    seq, out = _tiny_cli_case(tmp_path)
    assert_one_line_error(run("eval", "--dataset", seq), "needs --run OUT")
    with open(out / "tracks.txt", "a") as fh:
        fh.write("5,1,2\n")
    assert_one_line_error(run("eval", "--dataset", seq, "--run", out), "tracks.txt line 9",
                          "columns")
    (out / "tracks.txt").unlink()
    assert_one_line_error(run("eval", "--dataset", seq, "--run", out), "tracks.txt",
                          "does not exist")
    seq2, out2 = _tiny_cli_case(tmp_path / "b")
    (out2 / "run.json").unlink()
    assert_one_line_error(run("eval", "--dataset", seq2, "--run", out2), "run.json")
    (seq2 / "gt" / "gt.txt").write_text("1 1 0 0 10 20\n")
    (out2 / "run.json").write_text('{"fps": 1}')
    assert_one_line_error(run("eval", "--dataset", seq2, "--run", out2), "gt.txt line 1",
                          "MOTChallenge format")
    with pytest.raises(ConfigError):
        evaluate_tracking(seq, EvalOptions())


def test_trackeval_keeps_headless_opencv() -> None:
    # trackeval 1.3.0 must be installed with --no-deps: its opencv-python would replace the
    # headless cv2 (and a resolver may pick OpenCV 5, without HOGDescriptor).
    assert hasattr(cv2, "HOGDescriptor") and hasattr(cv2, "HOGDescriptor_getDefaultPeopleDetector")
    assert cv2.__version__.startswith("4.")


def test_sort_keeps_ids_and_waits_for_min_hits() -> None:
    sort = _peers().Sort()
    reported = []
    for f in range(8):
        boxes = np.array([[10 + 4 * f, 20, 30, 60], [200, 20, 30, 60]], float)
        if f >= 5:
            boxes = boxes[:1]    # the second person leaves
        reported.append({i: b for i, b, _ in sort.step(boxes, np.ones(len(boxes)))})
    assert [sorted(r) for r in reported] == [[1, 2]] * 3 + [[1, 2]] * 2 + [[1]] * 3
    np.testing.assert_allclose(reported[-1][1], [38, 20, 30, 60], atol=0.5)
    # A newcomer after the first 3 frames is reported only once it has 3 hits in a row.
    sort = _peers().Sort()
    for _ in range(4):
        sort.step(np.array([[0, 0, 10, 20]], float), np.ones(1))
    seen = [len(sort.step(np.array([[0, 0, 10, 20], [100, 0, 10, 20]], float), np.ones(2)))
            for _ in range(4)]
    assert seen == [1, 1, 1, 2]


def test_window_to_box() -> None:
    box = _peers().window_to_box(np.array([[100, 40, 64, 128]]))[0]
    # Person 96 px tall from 16 px below the window's top, 0.41 x 96 wide about x = 132.
    np.testing.assert_allclose(box, [132 - 0.41 * 48, 56, 0.41 * 96, 96])


def _tud(shared_data: Path) -> Path:
    seq = shared_data / "peds-seq" / "tud-campus"
    if not (seq / "gt" / "gt.txt").is_file():
        pytest.skip(f"TUD-Campus not found at {seq}")
    return seq


def _sort_on_public_detections(seq: Path, out: Path) -> Path:
    """SORT on TUD-Campus' public detections (det/det.txt): a real tracker output."""
    det = np.loadtxt(seq / "det" / "det.txt", delimiter=",")
    sort, rows = _peers().Sort(), []
    for frame in range(1, 72):
        d = det[det[:, 0] == frame]
        rows += [(frame, i, *b, s) for i, b, s in sort.step(d[:, 2:6], d[:, 6])]
    out.mkdir()
    write_mot(out / "tracks.txt", rows)
    (out / "run.json").write_text('{"fps": 25.0}')
    return out


@pytest.mark.shared_data
def test_cross_check_with_motmetrics_on_tud_campus(shared_data: Path, tmp_path: Path) -> None:
    import motmetrics as mm

    seq = _tud(shared_data)
    out = _sort_on_public_detections(seq, tmp_path / "sort")
    result = evaluate_run(find_sequence(seq), read_run(out))
    s, p = result.summary, result.prepared
    acc = mm.MOTAccumulator(auto_id=False)
    for t, frame in enumerate(p.frames):
        # motmetrics' iou_matrix calls np.asfarray (gone in numpy 2): our own 1 - IoU,
        # NaN beyond the 0.5 gate.
        iou = p.data["similarity_scores"][t]
        dist = np.where(iou >= 0.5, 1 - iou, np.nan)
        acc.update(p.gt_ids[t].tolist(), p.tracker_ids[t].tolist(), dist, frameid=int(frame))
    mh = mm.metrics.create()
    m = mh.compute(acc, metrics=["mota", "motp", "idf1", "num_switches", "num_false_positives",
                                 "num_misses", "precision", "recall"], name="tud").iloc[0]
    assert s["tp"] > 200 and 0.3 < s["mota"] < 0.95   # a real, imperfect tracker
    assert s["mota"] == pytest.approx(m["mota"], abs=1e-9)
    assert s["motp"] == pytest.approx(1 - m["motp"], abs=1e-9)   # similarity vs distance
    assert s["idf1"] == pytest.approx(m["idf1"], abs=1e-9)
    assert s["id_switches"] == m["num_switches"]
    assert (s["fp"], s["fn"]) == (m["num_false_positives"], m["num_misses"])
    # The per-frame CLEAR matching gives TrackEval's totals.
    c = result.clear
    assert (c.tp.sum(), c.fp.sum(), c.fn.sum(), c.idsw.sum()) == (
        s["tp"], s["fp"], s["fn"], s["id_switches"])


def _trackeval_reference(gt_root: Path, seq_name: str, tracks: Path, benchmark: str,
                         tmp_path: Path) -> dict:
    """HOTA / CLEAR / Identity through TrackEval's own MotChallenge2DBox reader."""
    from trackeval.datasets import MotChallenge2DBox

    trackers = tmp_path / "trackers" / "peer" / "data"
    trackers.mkdir(parents=True)
    shutil.copy(tracks, trackers / f"{seq_name}.txt")
    seqmap = tmp_path / "seqmap.txt"
    seqmap.write_text(f"name\n{seq_name}\n")
    dataset = MotChallenge2DBox({
        "GT_FOLDER": str(gt_root), "TRACKERS_FOLDER": str(tmp_path / "trackers"),
        "BENCHMARK": benchmark, "SPLIT_TO_EVAL": "train", "SEQMAP_FILE": str(seqmap),
        "SKIP_SPLIT_FOL": True, "TRACKERS_TO_EVAL": ["peer"], "PRINT_CONFIG": False,
        "GT_LOC_FORMAT": "{gt_folder}/{seq}/gt/gt.txt"})
    raw = dataset.get_raw_seq_data("peer", seq_name)
    data = dataset.get_preprocessed_seq_data(raw, "pedestrian")
    from trackeval.metrics import CLEAR, HOTA, Identity

    config = {"THRESHOLD": 0.5, "PRINT_CONFIG": False}
    return {"HOTA": HOTA().eval_sequence(data), "CLEAR": CLEAR(config).eval_sequence(data),
            "Identity": Identity(config).eval_sequence(data)}


def _assert_same(summary: dict, ref: dict) -> None:
    assert summary["hota"] == pytest.approx(float(np.mean(ref["HOTA"]["HOTA"])), abs=1e-12)
    assert summary["mota"] == pytest.approx(ref["CLEAR"]["MOTA"], abs=1e-12)
    assert summary["motp"] == pytest.approx(ref["CLEAR"]["MOTP"], abs=1e-12)
    assert summary["idf1"] == pytest.approx(ref["Identity"]["IDF1"], abs=1e-12)
    assert summary["id_switches"] == ref["CLEAR"]["IDSW"]


@pytest.mark.shared_data
def test_same_as_trackevals_own_reader_on_tud_campus(shared_data: Path, tmp_path: Path) -> None:
    seq = _tud(shared_data)
    out = _sort_on_public_detections(seq, tmp_path / "sort")
    summary = evaluate_run(find_sequence(seq), read_run(out)).summary
    # TrackEval's reader wants at least 8 columns; this gt.txt has MOT15's 7: pad with -1.
    copy = tmp_path / "gt" / seq.name
    (copy / "gt").mkdir(parents=True)
    shutil.copy(seq / "seqinfo.ini", copy / "seqinfo.ini")
    rows = (seq / "gt" / "gt.txt").read_text().split()
    (copy / "gt" / "gt.txt").write_text("".join(f"{r},-1,-1,-1\n" for r in rows))
    _assert_same(summary, _trackeval_reference(tmp_path / "gt", seq.name, out / "tracks.txt",
                                               "MOT15", tmp_path / "te"))


def test_same_as_trackevals_own_reader_with_distractors(tmp_path: Path) -> None:
    # MOT17-style ground truth where our ignore rule and TrackEval's agree: conf-0 rows are
    # distractor classes, and a conf-1 car is dropped without absorbing its box.
    gt = TINY_GT + [gt_row(f, 3, C, conf=0, cls=7) for f in (1, 2)] + [
        gt_row(3, 4, D, conf=1, cls=3), gt_row(4, 5, [200, 5, 10, 20], conf=1, cls=8)]
    tracks = [*TINY_TRACKS, (1, 50, *C), (3, 51, *D), (4, 52, *C)]
    seq = make_sequence(tmp_path / "gt" / "TINY-01", gt, [1, 2, 3, 4])
    out = make_run(tmp_path / "out", tracks, [1, 2, 3, 4])
    summary = evaluate_run(find_sequence(seq), read_run(out)).summary
    # Removed: 50 and 40 (on the static person), 52 (class 8); the car's box stays an FP.
    assert summary["ignored_track_boxes"] == 3 and summary["fp"] == 1
    _assert_same(summary, _trackeval_reference(tmp_path / "gt", "TINY-01", out / "tracks.txt",
                                               "MOT17", tmp_path / "te"))


@pytest.mark.shared_data
def test_hog_sort_peer_on_tud_campus(shared_data: Path, tmp_path: Path) -> None:
    peers = _peers()
    seq = _tud(shared_data)
    out = tmp_path / "peer"
    info = peers.run_peer(seq, out)
    assert info["frames"] == 71 and info["fps"] > 0
    s = evaluate_run(find_sequence(seq), read_run(out)).summary
    # Measured: HOTA 0.255, MOTA 0.351, IDF1 0.408, precision 0.959, recall 0.390.
    assert 0.30 <= s["mota"] <= 0.40
    assert 0.22 <= s["hota"] <= 0.29
    assert 0.35 <= s["idf1"] <= 0.46
    assert s["precision"] >= 0.9 and 0.34 <= s["recall"] <= 0.44
