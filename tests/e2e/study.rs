//! End-to-end tests of the study's concurrency (`experiment --jobs N`) and
//! of what it rests on: a run that starts at episode `e` (`run
//! --first-episode`) plays episode `e` exactly as a run from episode 0 does.

use crate::util::{
    Cmd, Proc, StudyNamespaces, comparable, namespace, read_trace, shm_files, study_files,
    temp_path,
};

// Episodes 2 and 3 through the processes, started at episode 2, are the
// in-process run's episodes 2 and 3, step for step (random-2: the robot's
// draws use the episode's real number too).
#[test]
fn a_run_from_episode_e_plays_episode_e() {
    let ns = namespace();
    let (process_trace, simulated_trace) = (temp_path("from2.jsonl"), temp_path("sim4.jsonl"));
    let common = ["--seed", "7", "--policy", "random-2"];
    let mut run = Cmd::run(&ns)
        .flag("--first-episode", 2)
        .extend(&common[..])
        .episodes(2)
        .trace(process_trace.display())
        .start();
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(stdout.contains("episode 2: return"), "{stdout}");
    assert!(stdout.contains("episode 3: return"), "{stdout}");
    let mut sim = Cmd::simulate()
        .episodes(4)
        .extend(&common[..])
        .trace(simulated_trace.display())
        .start();
    let (status, _) = sim.wait();
    assert!(status.success(), "{}", sim.stderr.join("\n"));
    let record = |l: &serde_json::Value| serde_json::json!([l["episode"], l["step"]]);
    let got: Vec<_> = read_trace(&process_trace).iter().map(record).collect();
    let want: Vec<_> = read_trace(&simulated_trace)
        .iter()
        .filter(|l| l["episode"].as_u64().unwrap() >= 2)
        .map(record)
        .collect();
    assert!(!got.is_empty());
    assert_eq!(got, want, "episodes 2 and 3 differ");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// The same study on one job, on three with each arm cut into blocks of 5
// runs ([0, 5), [5, 10), [10, 12)), and on three with a block per arm and
// steals of at least 2 runs (the first worker ends `none` while the others
// are starting theirs, so it steals): the same runs.csv and results.csv,
// byte for byte, the same table and results.json but for the measured
// times; a log file per block, the stolen ones named by what they played;
// nothing left in shared memory.
#[test]
fn a_study_gives_the_same_results_on_any_number_of_jobs() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let mut outs = Vec::new();
    for (k, jobs) in ["1", "3", "3"].into_iter().enumerate() {
        let out = temp_path(&format!("study-jobs-{k}"));
        let _ = std::fs::remove_dir_all(&out);
        let mut args = vec![
            "experiment",
            "--runs",
            "12",
            "--seed",
            "5",
            "--arms",
            "none,random-2,greedy-2",
            "--namespace",
            &ns,
            "--no-figures",
            "--quiet",
            "--jobs",
            jobs,
            "--out",
            out.to_str().unwrap(),
        ];
        match k {
            1 => args.extend(["--block-runs", "5"]),
            // One episode in flight: a block claims its episodes one by
            // one, so a block still starting has them all left to steal.
            2 => args.extend(["--steal-runs", "2", "--batch", "1"]),
            _ => {}
        }
        let mut exp = Proc::start("orchestrator", &args, None);
        let (status, _) = exp.wait();
        assert!(status.success(), "--jobs {jobs}: {}", exp.stderr.join("\n"));
        let left = study_files(&ns);
        assert!(left.is_empty(), "--jobs {jobs} left {left:?}");
        outs.push(out);
    }
    let read = |i: usize, name: &str| std::fs::read_to_string(outs[i].join(name)).unwrap();
    for name in ["runs.csv", "results.csv"] {
        assert_eq!(read(0, name), read(1, name), "{name} differs");
        assert_eq!(read(0, name), read(2, name), "{name} differs with steals");
    }
    assert_eq!(read(0, "runs.csv").lines().count(), 1 + 3 * 12);
    let (one, three) = (read(0, "table.txt"), read(1, "table.txt"));
    assert_eq!(comparable(&one), comparable(&three));
    assert!(one.contains("in 3 block(s) on 1 job(s)"), "{one}");
    assert!(three.contains("in 9 block(s) on 3 job(s)"), "{three}");
    let json = |i: usize| {
        let mut v: serde_json::Value = serde_json::from_str(&read(i, "results.json")).unwrap();
        for key in ["wall_seconds", "jobs", "blocks", "lost_wakeups_recovered"] {
            v.as_object_mut().unwrap().remove(key);
        }
        comparable(&serde_json::to_string_pretty(&v).unwrap())
    };
    assert_eq!(json(0), json(1), "results.json differs");
    assert_eq!(json(0), json(2), "results.json differs with steals");
    assert_eq!(comparable(&one), comparable(&read(2, "table.txt")));
    // One log per block: an arm cut in three has three.
    for arm in ["none", "random-2", "greedy-2"] {
        assert!(outs[0].join(format!("logs/{arm}.log")).is_file(), "{arm}");
        for (a, b) in [(0, 5), (5, 10), (10, 12)] {
            let log = outs[1].join(format!("logs/{arm}.{a}-{b}.log"));
            assert!(log.is_file(), "{}", log.display());
        }
    }
    // With steals: an arm's logs name ranges that cover its 12 runs once.
    let logs: Vec<String> = std::fs::read_dir(outs[2].join("logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut stolen = 0;
    for arm in ["none", "random-2", "greedy-2"] {
        let mut spans: Vec<(u64, u64)> = logs
            .iter()
            .filter_map(|l| l.strip_prefix(&format!("{arm}."))?.strip_suffix(".log"))
            .filter_map(|r| {
                let (a, b) = r.split_once('-')?;
                Some((a.parse().ok()?, b.parse().ok()?))
            })
            .collect();
        spans.sort_unstable();
        if spans.is_empty() {
            assert!(logs.contains(&format!("{arm}.log")), "{arm}: {logs:?}");
            continue;
        }
        stolen += spans.len() - 1;
        assert_eq!(spans.first().map(|s| s.0), Some(0), "{arm}: {logs:?}");
        assert_eq!(spans.last().map(|s| s.1), Some(12), "{arm}: {logs:?}");
        assert!(
            spans.windows(2).all(|w| w[0].1 == w[1].0),
            "{arm}: {logs:?}"
        );
    }
    assert!(stolen > 0, "no block was stolen from: {logs:?}");
}

/// `orchestrator experiment ARGS...`, which must succeed.
fn study(args: &[&str]) {
    let mut exp = Cmd::experiment().extend(args).start();
    let (status, _) = exp.wait();
    assert!(status.success(), "{args:?}: {}", exp.stderr.join("\n"));
}

/// `orchestrator ARGS...`, which must fail with bad input (2) and say
/// `says`.
fn refused(args: &[&str], says: &str) {
    let mut p = Proc::start("orchestrator", args, None);
    let (status, _) = p.wait();
    let text = p.stderr.join("\n");
    assert_eq!(status.code(), Some(2), "{args:?}: {text}");
    assert!(text.contains(says), "{args:?}: {text}");
}

// The study cut into 3 shards of 7 runs ([0, 2), [2, 4), [4, 7)), merged
// from its folders given out of order, writes the unsharded study's files:
// runs.csv, results.csv, the figures and the policy byte for byte, the
// table and results.json but for the timing.
#[test]
fn a_sharded_study_merges_into_the_unsharded_one() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let root = temp_path("sharded-study");
    let _ = std::fs::remove_dir_all(&root);
    let dir = |name: &str| root.join(name).to_str().unwrap().to_string();
    let common = [
        "--runs",
        "7",
        "--seed",
        "5",
        "--arms",
        "none,random-2,greedy-2",
        "--namespace",
        &ns,
        "--quiet",
    ];
    study(&[&common[..], &["--out", &dir("whole")]].concat());
    for i in 1..=3 {
        let shard = format!("{i}/3");
        study(
            &[
                &common[..],
                &["--shard", &shard, "--out", &dir(&format!("s{i}"))],
            ]
            .concat(),
        );
    }
    let left = study_files(&ns);
    assert!(left.is_empty(), "the studies left {left:?}");
    let (s1, s2, s3, merged) = (dir("s1"), dir("s2"), dir("s3"), dir("merged"));
    let mut merge = Cmd::experiment()
        .arg("merge")
        .arg(&s3)
        .arg(&s1)
        .arg(&s2)
        .out(&merged)
        .arg("--quiet")
        .start();
    let (status, _) = merge.wait();
    assert!(status.success(), "{}", merge.stderr.join("\n"));

    let read = |name: &str, file: &str| std::fs::read(root.join(name).join(file)).unwrap();
    let mut compared = 0;
    for entry in std::fs::read_dir(root.join("whole")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let exact = [".csv", ".png", ".svg", ".postcard"];
        if exact.iter().any(|ext| name.ends_with(ext)) {
            assert!(
                read("whole", &name) == read("merged", &name),
                "{name} differs"
            );
            compared += 1;
        }
    }
    // results.csv, runs.csv, policy.postcard and three figures in two formats.
    assert_eq!(compared, 9);
    let text = |name: &str, file: &str| String::from_utf8(read(name, file)).unwrap();
    assert_eq!(text("merged", "runs.csv").lines().count(), 1 + 3 * 7);
    let (whole, sharded) = (text("whole", "table.txt"), text("merged", "table.txt"));
    assert_eq!(comparable(&whole), comparable(&sharded));
    assert!(sharded.contains("summed over 3 shards"), "{sharded}");
    let json = |name: &str| {
        let mut v: serde_json::Value = serde_json::from_str(&text(name, "results.json")).unwrap();
        assert!(v["shards"].is_u64());
        for key in [
            "wall_seconds",
            "jobs",
            "blocks",
            "shards",
            "lost_wakeups_recovered",
        ] {
            v.as_object_mut().unwrap().remove(key);
        }
        comparable(&serde_json::to_string_pretty(&v).unwrap())
    };
    assert_eq!(json("whole"), json("merged"), "results.json differs");
}

// A merge of shards that are not every shard of one study, each once, is
// refused before it writes anything, naming what is wrong; so are shards
// that cannot be cut.
#[test]
fn merge_refuses_missing_duplicated_foreign_and_damaged_shards() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let root = temp_path("refused-shards");
    let _ = std::fs::remove_dir_all(&root);
    let dir = |name: &str| root.join(name).to_str().unwrap().to_string();
    let common = [
        "--runs",
        "2",
        "--arms",
        "none",
        "--namespace",
        &ns,
        "--quiet",
        "--no-figures",
    ];
    for (name, extra) in [
        ("s1", ["--shard", "1/2", "--seed", "1"]),
        ("s2", ["--shard", "2/2", "--seed", "1"]),
        ("foreign", ["--shard", "2/2", "--seed", "2"]),
    ] {
        study(&[&common[..], &extra[..], &["--out", &dir(name)]].concat());
    }
    std::fs::create_dir_all(root.join("damaged")).unwrap();
    let mut bytes = std::fs::read(root.join("s2/shard.postcard")).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(root.join("damaged/shard.postcard"), bytes).unwrap();
    std::fs::create_dir_all(root.join("empty")).unwrap();

    let out = dir("out");
    let merge = |dirs: &[&str], says: &str| {
        let args: Vec<String> = dirs.iter().map(|d| dir(d)).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(
            &[&["experiment", "merge", "--out", &out][..], &args].concat(),
            says,
        );
        assert!(!root.join("out").exists(), "a refused merge wrote {out}");
    };
    merge(&["s1"], "1 of the 2 shards is missing: 2/2");
    merge(&["s1", "s2", "s2"], "s2 is given twice");
    merge(&["s1", "foreign"], "its seed is 2, not 1");
    merge(&["s1", "damaged"], "it is corrupt");
    merge(&["s1", "empty"], "it has no shard.postcard");
    merge(&["s1", "nowhere"], "is not a folder");
    for (shard, says) in [
        ("0/2", "numbered 1 to 2"),
        ("3/2", "numbered 1 to 2"),
        ("3/3", "would leave some empty"),
        ("2", "write I/N"),
    ] {
        refused(
            &[&["experiment"], &common[..], &["--shard", shard]].concat(),
            says,
        );
    }
}
