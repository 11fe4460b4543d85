//! Every rejected value at each command's job boundary (issue "One validated job"), one table
//! per command: the command line, what the message must say, and the exit status (1 for a
//! value the job refuses, 2 for clap's usage errors). The files named do not exist, so a
//! value refused before any file is read is the only way a row can pass.

use assert_cmd::Command;

/// (arguments, words the message must hold, exit status)
type Row = (&'static [&'static str], &'static [&'static str], i32);

fn check(bin: &str, rows: &[Row]) {
    let dir = tempfile::tempdir().unwrap();
    let mut problems = Vec::new();
    for (args, needles, status) in rows {
        let o = Command::cargo_bin(bin)
            .unwrap()
            .current_dir(dir.path())
            .args(*args)
            .timeout(std::time::Duration::from_secs(60))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(*status) || !needles.iter().all(|n| err.contains(n)) {
            problems.push(format!(
                "{bin} {}: status {:?} (expected {status}), stderr {err:?} (expected {needles:?})",
                args.join(" "),
                o.status.code()
            ));
        }
        if err.contains("cannot open") || err.contains("No such file") {
            problems.push(format!(
                "{bin} {}: read a file before refusing the value: {err:?}",
                args.join(" ")
            ));
        }
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "refused jobs wrote {left:?}");
    assert!(
        problems.is_empty(),
        "{} row(s) failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn the_clip_job_refuses_each_bad_value_by_name() {
    const P: &str = "photo.png";
    check(
        "tnvs",
        &[
            (&["-o", "a.gif"], &["expected an input photo"], 1),
            (&[P], &["expected an output"], 1),
            (&[P, "-o", "a.gif", "--fov", "0"], &["--fov"], 1),
            (&[P, "-o", "a.gif", "--fov", "200"], &["--fov"], 1),
            (&[P, "-o", "a.gif", "--fps", "0"], &["--fps", "(0, 120]"], 1),
            (&[P, "-o", "a.gif", "--fps", "500"], &["--fps"], 1),
            (
                &[P, "-o", "a.gif", "--exposure", "0"],
                &["--exposure", "up to 1e6"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--exposure", "2e6"],
                &["--exposure", "up to 1e6"],
                1,
            ),
            (&[P, "-o", "a.gif", "--exposure", "NaN"], &["--exposure"], 1),
            (
                &[P, "-o", "a.gif", "--threads", "5000"],
                &["--threads", "1024"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--infer-threads", "0"],
                &["--infer-threads", "1 to 64"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--size", "0x10"],
                &["--size", "1 to 16384"],
                1,
            ),
            (&[P, "-o", "a.gif", "--ior", "0.5"], &["--ior", "[1, 5]"], 1),
            (&[P, "-o", "a.gif", "--ior", "1.3,x"], &["--ior"], 1),
            (
                &[P, "-o", "a.gif", "--angles", "0:1:0"],
                &["--angles", "STEP"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--model", "paper", "--angles", "60"],
                &["--angles", "±45°"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--angles=-9:9:0.001"],
                &["--angles", "at most 1000"],
                1,
            ),
            (
                &[
                    P, "-o", "a.gif", "--ior", "1.3,1.5", "--env", "a.exr", "--env", "b.exr",
                ],
                &["one sweep at a time"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--ior", "1.3,1.5", "--bounces", "all"],
                &["needs --bounces 2"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--ior", "1.3,1.5", "--angles=-3:3:1"],
                &["--angles", "one view"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--angles=-9:9:0.02", "--pingpong"],
                &["1800 frames", "at most 1000"],
                1,
            ),
            (&[P, "-o", "a.bmp"], &["a.bmp", ".gif"], 1),
            (&[P, "-o", "-"], &["--format"], 1),
            (
                &[P, "-o", "-", "--format", "webm"],
                &["--format", "gif, mp4 or png"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--format", "mp4"],
                &["--format mp4", "a.gif"],
                1,
            ),
            (&[P, "-o", "view.png"], &["view.png", "one frame", "19"], 1),
            (&[P, "-o", "no/such/folder/a.gif"], &["no/such/folder"], 1),
            (
                &[P, "-o", "a.gif", "--ffmpeg-gif", "--no-ffmpeg"],
                &["--no-ffmpeg"],
                2,
            ),
            (&[P, "-o", "a.gif", "--tir", "sometimes"], &["--tir"], 2),
            (&[P, "-o", "a.gif", "--bounces", "3"], &["--bounces"], 2),
            (
                &[P, "-o", "a.gif", "--model", "paper", "--spp", "4"],
                &["--spp", "--model revolution, layers"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--model", "photo", "--spp", "4"],
                &["--spp", "sample each pixel once"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--model", "copy", "--spp", "4"],
                &["--spp", "sample each pixel once"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--model", "copy", "--ior", "1.3,1.5"],
                &["--model copy", "IoR sweep"],
                1,
            ),
            (
                &[P, "-o", "a.gif", "--model", "layers", "--bounces", "2"],
                &["--model", "--bounces"],
                2,
            ),
            (
                &[P, "-o", "a.gif", "--bounces", "layers", "--spp", "0"],
                &["--spp", "1 to 64"],
                1,
            ),
        ],
    );
}

#[test]
fn shade_normals_and_batch_refuse_each_bad_value_by_name() {
    const N: &str = "n.exr";
    check(
        "tnvs",
        &[
            (
                &[
                    "shade", N, "--env", "e.exr", "-o", "v.png", "--angle", "NaN",
                ],
                &["--angle"],
                1,
            ),
            (
                &["shade", N, "--env", "e.exr", "-o", "v.png", "--yaw", "inf"],
                &["--yaw"],
                1,
            ),
            (
                &["shade", N, "--env", "e.exr", "-o", "v.png", "--fov", "0"],
                &["--fov"],
                1,
            ),
            (
                &[
                    "shade",
                    N,
                    "--env",
                    "e.exr",
                    "-o",
                    "v.png",
                    "--threads",
                    "5000",
                ],
                &["--threads"],
                1,
            ),
            (
                &["shade", N, "--env", "e.exr", "-o", "v.png", "--ior", "9"],
                &["--ior", "[1, 5]"],
                1,
            ),
            (
                &[
                    "shade",
                    N,
                    "--env",
                    "e.exr",
                    "-o",
                    "v.png",
                    "--exposure",
                    "0",
                ],
                &["--exposure"],
                1,
            ),
            (
                &["shade", N, "--env", "e.exr", "-o", "v.bmp"],
                &["v.bmp"],
                1,
            ),
            (
                &[
                    "shade",
                    N,
                    "--env",
                    "e.exr",
                    "-o",
                    "v.png",
                    "--bounces",
                    "all",
                ],
                &["--bounces"],
                2,
            ),
            (
                &["normals", "p.png", "-o", "n.exr", "--angle", "60"],
                &["--angle", "±45"],
                1,
            ),
            (
                &["normals", "p.png", "-o", "n.exr", "--fov", "0"],
                &["--fov"],
                1,
            ),
            (&["normals", "p.png", "-o", "n.png"], &["n.png", ".exr"], 1),
            (
                &["mesh", "p.png", "-o", "m.obj", "--fov", "0"],
                &["--fov: expected a horizontal field of view"],
                1,
            ),
            (
                &["mesh", "p.png", "-o", "m.obj", "--ior", "9"],
                &["--ior: expected a refractive index in [1, 5]"],
                1,
            ),
            (
                &["mesh", "p.png", "-o", "m.obj", "--exposure", "0"],
                &["--exposure: expected a positive factor", "up to 1e6"],
                1,
            ),
            (
                &["batch", "jobs.tsv", "--jobs", "0"],
                &["--jobs", "1 to 64"],
                1,
            ),
            (
                &["batch", "jobs.tsv", "--shard", "0/8"],
                &["--shard", "I/N"],
                1,
            ),
        ],
    );
}

#[test]
fn the_synthesizer_refuses_each_bad_value_by_name() {
    check(
        "tnvs-synth",
        &[
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.exr",
                    "--spp", "0",
                ],
                &["--spp"],
                1,
            ),
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.exr",
                    "--depth", "0",
                ],
                &["--depth"],
                1,
            ),
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.exr",
                    "--size", "0x0",
                ],
                &["--size", "1 to 16384"],
                1,
            ),
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.exr",
                    "--ior", "0.5",
                ],
                &["--ior"],
                1,
            ),
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.exr",
                    "--fov", "0",
                ],
                &["--fov"],
                1,
            ),
            (
                &[
                    "render", "--shape", "sphere", "--angle", "0", "--env", "e.exr", "-o", "v.png",
                ],
                &["v.png", ".exr"],
                1,
            ),
            (
                &[
                    "dataset", "--out", "d", "--count", "0", "--seed", "1", "--envs", "envs",
                ],
                &["--count"],
                1,
            ),
            (
                &[
                    "dataset",
                    "--out",
                    "d",
                    "--count",
                    "2",
                    "--seed",
                    "1",
                    "--envs",
                    "envs",
                    "--min-weight",
                    "1",
                ],
                &["--min-weight"],
                1,
            ),
            (
                &[
                    "dataset", "--out", "d", "--count", "2", "--seed", "1", "--envs", "envs",
                    "--crop", "3",
                ],
                &["--crop"],
                1,
            ),
            (
                &[
                    "dataset",
                    "--out",
                    "d",
                    "--count",
                    "2",
                    "--seed",
                    "1",
                    "--envs",
                    "envs",
                    "--test-fraction",
                    "0",
                ],
                &["--test-fraction"],
                1,
            ),
            (
                &[
                    "dataset", "--out", "d", "--count", "2", "--seed", "1", "--envs", "envs",
                    "--views", "1:0:1",
                ],
                &["--views", "START ≤ END"],
                1,
            ),
            (
                &[
                    "dataset", "--out", "d", "--count", "2", "--seed", "1", "--envs", "envs",
                    "--size", "9",
                ],
                &["--size"],
                1,
            ),
        ],
    );
}
