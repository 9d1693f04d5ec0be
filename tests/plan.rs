//! `umbral plan`: shards along the trajectory, the input files each one
//! needs, and the Slurm batch script, on a simulated street cut into tiles.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use umbral::io::las_writer::LasWriter;
use umbral::io::open_cloud;
use umbral::io::trajectory::{read_trajectory, TrajectoryOptions};
use umbral::model::PointColumns;

const BIN: &str = env!("CARGO_BIN_EXE_umbral");
const LENGTH_M: f64 = 120.0;

fn sim_config() -> umbral::sim::SimConfig {
    let mut cfg = umbral::sim::SimConfig {
        seed: 11,
        ..Default::default()
    };
    cfg.street.length = LENGTH_M;
    cfg.scanner.density_scale = 0.25;
    cfg
}

/// The street and its cloud cut into three 40 m tiles across the street's
/// length (tile k holds the points whose along-street coordinate is in
/// [40k, 40(k+1)) m). Made once.
fn street() -> &'static (PathBuf, Vec<PathBuf>, u64) {
    static S: OnceLock<(PathBuf, Vec<PathBuf>, u64)> = OnceLock::new();
    S.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let _ = umbral::sim::run(&sim_config(), &dir, false).unwrap();
        let mut src = open_cloud(&dir.join("cloud.laz")).unwrap();
        let mut all = PointColumns::default();
        let mut c = PointColumns::default();
        while src.read_chunk(1 << 20, &mut c).unwrap() > 0 {
            all.append(&c);
        }
        let traj =
            read_trajectory(&dir.join("trajectory.csv"), &TrajectoryOptions::default()).unwrap();
        let (a, b) = (&traj.points[0], traj.points.last().unwrap());
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len = dx.hypot(dy);
        let mut tiles = Vec::new();
        for k in 0..3 {
            let lo = if k == 0 {
                f64::NEG_INFINITY
            } else {
                40.0 * k as f64
            };
            let hi = if k == 2 {
                f64::INFINITY
            } else {
                40.0 * (k + 1) as f64
            };
            let idx: Vec<usize> = (0..all.len())
                .filter(|&i| {
                    let s = ((all.x[i] - a.x) * dx + (all.y[i] - a.y) * dy) / len;
                    (lo..hi).contains(&s)
                })
                .collect();
            let p = dir.join(format!("tile-{k}.laz"));
            let mut w =
                LasWriter::create(&p, &umbral::sim::cloud_writer_config(&sim_config())).unwrap();
            w.write(&all.select(&idx)).unwrap();
            let _ = w.finish().unwrap();
            tiles.push(p);
        }
        (dir, tiles, all.len() as u64)
    })
}

fn plan(out: &Path, extra: &[&str]) -> std::process::Output {
    let (dir, tiles, _) = street();
    Command::new(BIN)
        .arg("plan")
        .args(tiles)
        .arg("-t")
        .arg(dir.join("trajectory.csv"))
        .arg("-o")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn three_shards_cover_every_stretch_once_and_name_their_tiles() {
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("plan-a");
    let o = plan(&out, &["--shards", "3", "--profile", "uk"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = read_json(&out.join("plan.json"));
    assert_eq!(p["format"], "umbral-plan/1");
    let n = p["stretches"].as_u64().unwrap();
    assert_eq!(n, (LENGTH_M / 5.0) as u64, "5 m stretches over 120 m");
    let shards = p["shards"].as_array().unwrap();
    assert_eq!(shards.len(), 3);
    // Contiguous, in order, every stretch owned once.
    let mut next = 0;
    let mut last_time = f64::NEG_INFINITY;
    for (k, s) in shards.iter().enumerate() {
        assert_eq!(s["id"].as_u64().unwrap(), k as u64);
        let r = s["stretches"].as_array().unwrap();
        assert_eq!(r[0].as_u64().unwrap(), next);
        next = r[1].as_u64().unwrap();
        let t = s["time_s"].as_array().unwrap();
        assert!(t[0].as_f64().unwrap() >= last_time);
        last_time = t[1].as_f64().unwrap();
    }
    assert_eq!(next, n);
    // A shard lists exactly the tiles whose header box meets its box (the
    // owned stretches grown by the path distance, the overlap and a vector
    // length); it always lists the tiles along its own stretches, and the
    // selection leaves some tile out somewhere.
    let inputs = |k: usize| -> Vec<u64> {
        shards[k]["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect()
    };
    let tile_boxes: Vec<_> = street()
        .1
        .iter()
        .map(|t| open_cloud(t).unwrap().info().bounds.unwrap())
        .collect();
    for (k, s) in shards.iter().enumerate() {
        let b: Vec<f64> = s["bbox"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let expect: Vec<u64> = tile_boxes
            .iter()
            .enumerate()
            .filter(|(_, t)| {
                t.min[0] <= b[2] && b[0] <= t.max[0] && t.min[1] <= b[3] && b[1] <= t.max[1]
            })
            .map(|(i, _)| i as u64)
            .collect();
        assert_eq!(inputs(k), expect, "shard {k}");
    }
    assert!(inputs(0).starts_with(&[0, 1]) && inputs(2).ends_with(&[1, 2]));
    assert!(
        (0..3).any(|k| inputs(k).len() < 3),
        "every shard reads every tile"
    );
    // The estimates cover every point at least once.
    let total: u64 = shards
        .iter()
        .map(|s| s["estimated_points"].as_u64().unwrap())
        .sum();
    assert!(total >= street().2, "{total} < {}", street().2);
    // The options every shard runs with.
    assert_eq!(p["diagnose"]["profile"], "uk");
    assert_eq!(p["config_hash"].as_str().unwrap().len(), 16);
    assert_eq!(p["inputs"].as_array().unwrap().len(), 3);

    // The batch script: an array over the shards, valid bash, one log per task.
    let script = std::fs::read_to_string(out.join("umbral-array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-2\n"), "{script}");
    assert!(script.contains("#SBATCH --cpus-per-task=2\n"));
    assert!(script.contains("#SBATCH --mem=2048M\n"));
    assert!(script.contains(&format!("--output={}/logs/shard-%a.out", out.display())));
    assert!(script.contains("--shard \"$SLURM_ARRAY_TASK_ID\""));
    assert!(!script.contains('@'), "a placeholder was left: {script}");
    let syntax = Command::new("bash")
        .arg("-n")
        .arg(out.join("umbral-array.sbatch"))
        .status()
        .unwrap();
    assert!(syntax.success());
    assert!(out.join("logs").is_dir());
}

#[test]
fn shard_length_and_config_hash_follow_the_options() {
    let work = tempfile::tempdir().unwrap();
    let a = work.path().join("by-length");
    let o = plan(&a, &["--shard-length", "0.04km"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pa = read_json(&a.join("plan.json"));
    // 120 m in 40 m shards: borders at 40 and 80 m.
    let shards = pa["shards"].as_array().unwrap();
    assert_eq!(shards.len(), 3);
    assert_eq!(shards[1]["station_m"][0].as_f64().unwrap().round(), 40.0);
    let b = work.path().join("other-profile");
    assert!(plan(&b, &["--shards", "2", "--profile", "us-ada"])
        .status
        .success());
    let pb = read_json(&b.join("plan.json"));
    assert_ne!(pa["config_hash"], pb["config_hash"]);
    let c = work.path().join("same-as-a");
    assert!(plan(&c, &["--shards", "7"]).status.success());
    assert_eq!(
        read_json(&c.join("plan.json"))["config_hash"],
        pa["config_hash"]
    );
}

#[test]
fn bad_plan_options_are_clear_errors() {
    let work = tempfile::tempdir().unwrap();
    for (args, says) in [
        (
            &["--shards", "2", "--shard-length", "10"][..],
            "exactly one of",
        ),
        (&[][..], "exactly one of"),
        (&["--shards", "0"][..], "--shards"),
        (&["--shard-length=-5"][..], "--shard-length"),
    ] {
        let o = plan(&work.path().join("p"), args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    }
    let spaced = work.path().join("my plan");
    let o = plan(&spaced, &["--shards", "2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("my plan"));
    assert!(!spaced.join("plan.json").exists());
}

fn umbral(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(BIN).args(args).output().unwrap()
}

/// Every file of a diagnose output directory, summary.json without its
/// "run" block (timings).
fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let mut bytes = std::fs::read(&p).unwrap();
            if name == "summary.json" {
                let mut j: Value = serde_json::from_slice(&bytes).unwrap();
                j.as_object_mut().unwrap().remove("run");
                bytes = serde_json::to_vec_pretty(&j).unwrap();
            }
            (name, bytes)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn shards_then_merge_equal_one_run_byte_for_byte() {
    let (dir, tiles, _) = street();
    let work = tempfile::tempdir().unwrap();
    let single = work.path().join("single");
    let mut args: Vec<&std::ffi::OsStr> = vec!["diagnose".as_ref()];
    args.extend(tiles.iter().map(|t| t.as_os_str()));
    let traj = dir.join("trajectory.csv");
    args.extend([
        "-t".as_ref(),
        traj.as_os_str(),
        "-o".as_ref(),
        single.as_os_str(),
    ]);
    let o = umbral(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = read_json(&single.join("summary.json"));
    assert!(
        s["counts"]["steps"].as_u64().unwrap() > 0,
        "the street has barrier steps"
    );

    let p = work.path().join("plan");
    assert!(plan(&p, &["--shards", "3"]).status.success());
    let merged = work.path().join("merged");
    // Merging before every shard ran names the missing ones.
    for k in [0usize, 2] {
        let o = umbral(&[
            "diagnose".as_ref(),
            "--plan".as_ref(),
            p.as_os_str(),
            "--shard".as_ref(),
            k.to_string().as_ref(),
        ]);
        assert!(
            o.status.success(),
            "shard {k}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let o = umbral(&[
        "merge".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("shard 1:") && !err.contains("shard 0:"),
        "{err}"
    );
    assert!(!merged.join("summary.json").exists());
    // A failed task: its error log's last line is quoted.
    std::fs::write(
        p.join("logs").join("shard-1.err"),
        "slurmstepd: error: *** JOB 7 ON node1 CANCELLED DUE TO TIME LIMIT ***\n\n",
    )
    .unwrap();
    let o = umbral(&[
        "merge".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("shard 1: not finished; its log ends: slurmstepd: error: *** JOB 7"),
        "{err}"
    );
    // A shard made with another configuration is refused, and named.
    let done2 = p.join("shards").join("2").join("shard.json");
    let kept = std::fs::read_to_string(&done2).unwrap();
    let mut foreign: Value = serde_json::from_str(&kept).unwrap();
    foreign["config_hash"] = Value::String("0123456789abcdef".into());
    std::fs::write(&done2, foreign.to_string()).unwrap();
    let o = umbral(&[
        "merge".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("2 of 3 shards cannot be merged")
            && err.contains("shard 2: made with another configuration (hash 0123456789abcdef"),
        "{err}"
    );
    assert!(!merged.join("summary.json").exists());
    std::fs::write(&done2, kept).unwrap();

    // Shard 1 on its own (as a resubmitted array task), then the merge.
    let o = umbral(&[
        "diagnose".as_ref(),
        "--plan".as_ref(),
        p.as_os_str(),
        "--shard".as_ref(),
        "1".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = umbral(&[
        "merge".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (outputs(&single), outputs(&merged));
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name} differs between the single run and the merge"
        );
    }

    // The same plan run locally, two shards at a time, merged again.
    let q = work.path().join("plan-local");
    assert!(plan(&q, &["--shards", "4"]).status.success());
    let local = work.path().join("local");
    let o = umbral(&[
        "run-plan".as_ref(),
        q.as_os_str(),
        "--jobs".as_ref(),
        "2".as_ref(),
        "-o".as_ref(),
        local.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(outputs(&local) == a, "run-plan differs from the single run");
}

/// A one-node Slurm cluster started by `scripts/slurm_local.sh` in a temp
/// dir, stopped (by the PIDs it recorded) when dropped.
struct Cluster {
    dir: PathBuf,
    script: PathBuf,
}

impl Cluster {
    fn start(dir: PathBuf) -> Cluster {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm_local.sh");
        let o = Command::new("bash")
            .arg(&script)
            .arg("start")
            .arg(&dir)
            .output()
            .unwrap();
        let c = Cluster { dir, script };
        assert!(
            o.status.success(),
            "slurm_local.sh start failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        c
    }

    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(&self.script)
            .arg("stop")
            .arg(&self.dir)
            .status();
    }
}

/// The cluster test: a real one-node Slurm (installed by .ci/run)
/// runs the plan's job array for a 4-shard street; the merge equals a
/// single run byte for byte.
#[test]
fn slurm_job_array_then_merge_equal_one_run() {
    if Command::new("slurmctld").arg("-V").output().is_err() {
        assert!(
            std::env::var_os("UMBRAL_SKIP_SLURM").is_some(),
            "slurmctld not found: install Debian's slurm-wlm and munge (.ci/run does: \
             scripts/slurm_local.sh install), or set UMBRAL_SKIP_SLURM=1 to skip this test"
        );
        eprintln!("plan: Slurm not installed, skipped (UMBRAL_SKIP_SLURM is set)");
        return;
    }
    let (dir, tiles, _) = street();
    let work = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(work.path().join("cluster"));
    let p = work.path().join("plan-slurm");
    let o = plan(&p, &["--shards", "4", "--umbral", BIN]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t0 = std::time::Instant::now();
    let o = Command::new("sbatch")
        .arg("--wait")
        .arg(p.join("umbral-array.sbatch"))
        .env("SLURM_CONF", cluster.conf())
        .output()
        .unwrap();
    let logs: String = (0..4)
        .map(|k| std::fs::read_to_string(p.join(format!("logs/shard-{k}.err"))).unwrap_or_default())
        .collect();
    assert!(
        o.status.success(),
        "sbatch --wait failed: {}{}\nlogs: {logs}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!(
        "plan: 4-shard array ran in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    for k in 0..4 {
        assert!(
            p.join(format!("shards/{k}/shard.json")).exists(),
            "shard {k} did not finish; logs: {logs}"
        );
        let out = std::fs::read_to_string(p.join(format!("logs/shard-{k}.out"))).unwrap();
        assert!(out.contains(&format!("shard {k}: stretches")), "{out}");
    }
    drop(cluster);

    let merged = work.path().join("merged");
    let o = umbral(&[
        "merge".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let single = work.path().join("single");
    let mut args: Vec<&std::ffi::OsStr> = vec!["diagnose".as_ref()];
    args.extend(tiles.iter().map(|t| t.as_os_str()));
    let traj = dir.join("trajectory.csv");
    args.extend([
        "-t".as_ref(),
        traj.as_os_str(),
        "-o".as_ref(),
        single.as_os_str(),
    ]);
    assert!(umbral(&args).status.success());
    assert!(
        outputs(&merged) == outputs(&single),
        "the Slurm merge differs from the single run"
    );
}

/// For the door-wide steps `found` by one run (`[x, y, width]`), the
/// vector length that puts a stretch border closest to the middle of one
/// of them: (that length, the border's station, the step).
fn step_on_a_border(found: &[[f64; 3]]) -> (f64, f64, [f64; 3]) {
    use umbral::trajectory::{segment, PathSample, SegmentParams};
    let (dir, _, _) = street();
    let traj = read_trajectory(&dir.join("trajectory.csv"), &TrajectoryOptions::default()).unwrap();
    let samples: Vec<PathSample> = traj
        .points
        .iter()
        .map(|p| PathSample::timed(p.time, p.x, p.y, p.z))
        .collect();
    let steps: Vec<&[f64; 3]> = found.iter().filter(|s| s[2] >= 0.9).collect();
    assert!(
        !steps.is_empty(),
        "one run finds a door-wide step: {found:?}"
    );
    let mut best: Option<(f64, f64, f64, [f64; 3])> = None;
    for k in 0..=80 {
        let l = 4.0 + 0.05 * k as f64;
        let params = SegmentParams {
            vector_length_m: l,
            ..SegmentParams::default()
        };
        let seg = segment(&samples, &params).unwrap();
        let fs = seg.stretches();
        let total = fs[fs.len() - 1].station_end - fs[0].station_start;
        for s in &steps {
            // The border must be between two shards: `--shard-length L`
            // cuts at L only when more than L / 2 of the street follows
            // (`plan::split_by_length`), so within the first 60 %.
            for f in fs
                .iter()
                .filter(|f| f.station_end - fs[0].station_start < 0.6 * total)
            {
                let d = f.to_local([s[0], s[1], f.origin[2]])[0] - f.length_m();
                if best.is_none_or(|b| d.abs() < b.0) {
                    best = Some((d.abs(), l, f.station_end, **s));
                }
            }
        }
    }
    let (off, l, station, step) = best.unwrap();
    assert!(off < 0.05, "no vector length puts a border through a step");
    (l, station, step)
}

#[test]
fn a_step_on_a_shard_border_is_found_once_whole() {
    let (dir, tiles, _) = street();
    let work = tempfile::tempdir().unwrap();
    let traj = dir.join("trajectory.csv");
    let run = |out: &Path, extra: &[&std::ffi::OsStr]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["diagnose".as_ref()];
        args.extend(tiles.iter().map(|t| t.as_os_str()));
        args.extend([
            "-t".as_ref(),
            traj.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
        ]);
        args.extend(extra);
        let o = umbral(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let rows = |out: &Path| -> Vec<[f64; 3]> {
        let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
        lines
            .map(|l| l.split(',').collect::<Vec<&str>>())
            .map(|v| ["x", "y", "width_m"].map(|k| v[col(k)].parse::<f64>().unwrap()))
            .collect()
    };
    // The steps one run finds at the default vector length.
    let plain = work.path().join("plain");
    run(&plain, &[]);
    let (l, station, step) = step_on_a_border(&rows(&plain));
    let (xy, width) = ([step[0], step[1]], step[2]);
    let cfg = work.path().join("seg.toml");
    std::fs::write(&cfg, format!("[segmentation]\nvector_length_m = {l}\n")).unwrap();
    // Shards of `station` metres: the first border is the one through the step.
    let p = work.path().join("plan");
    let length = format!("{station}");
    let o = plan(
        &p,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--shard-length",
            &length,
            "--points",
            "steps",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pj = read_json(&p.join("plan.json"));
    let first_end = pj["shards"][0]["station_m"][1].as_f64().unwrap();
    assert!(
        (first_end - station).abs() < 1e-6,
        "{first_end} vs {station}"
    );
    let merged = work.path().join("merged");
    let o = umbral(&[
        "run-plan".as_ref(),
        p.as_os_str(),
        "--jobs".as_ref(),
        "2".as_ref(),
        "-o".as_ref(),
        merged.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let near: Vec<f64> = rows(&merged)
        .iter()
        .filter(|r| (r[0] - xy[0]).hypot(r[1] - xy[1]) < 1.0)
        .map(|r| r[2])
        .collect();
    assert_eq!(
        near.len(),
        1,
        "one barrier step at the shard border: {near:?}"
    );
    assert!(near[0] > 0.8 * width, "whole: width {} of {width}", near[0]);
    // And the same as one run with that configuration.
    let single = work.path().join("single");
    run(
        &single,
        &[
            "--config".as_ref(),
            cfg.as_os_str(),
            "--points".as_ref(),
            "steps".as_ref(),
        ],
    );
    assert!(outputs(&merged) == outputs(&single));
}
