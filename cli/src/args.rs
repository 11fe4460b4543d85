//! The text values of the command lines, parsed once for `tnvs` and `tnvs-synth` alike:
//! sizes (`WIDTHxHEIGHT`), ranges (`START:END:STEP` or one number), refractive-index lists and
//! the output (`-o`, `--format`). Each parser names its flag and says what it expected (the
//! library's checks say what a value must be; the flag is added here); the limits are
//! constants here.

use crate::flagged::Flagged;
use anyhow::{bail, ensure, Context, Result};
use tnvs::quantity::Ior;

/// The largest side of an image either program makes.
pub const MAX_SIDE: usize = 16384;

/// The views of a clip and of a dataset object unless told otherwise: the paper's ±9°, 1° apart.
pub const DEFAULT_VIEWS: &str = "-9:9:1";

/// The most frames one clip may have.
pub const MAX_FRAMES: usize = 1000;

/// Parses `WIDTHxHEIGHT` (`x`, `X` or `×`; each side 1 to [`MAX_SIDE`]) for `flag`.
pub fn parse_size(flag: &str, s: &str) -> Result<(usize, usize)> {
    let parsed = s.split_once(['x', 'X', '×']).and_then(|(w, h)| {
        Some((
            w.trim().parse::<usize>().ok()?,
            h.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((w, h)) if (1..=MAX_SIDE).contains(&w) && (1..=MAX_SIDE).contains(&h) => Ok((w, h)),
        _ => bail!("{flag}: expected WIDTHxHEIGHT with each side 1 to {MAX_SIDE}, such as 480x360; got {s:?}"),
    }
}

/// Parses `START:END:STEP` (finite, STEP > 0, START ≤ END, at most `max` values) or a single
/// number, for `flag`; `example` is quoted in the message.
pub fn parse_range(flag: &str, s: &str, example: &str, max: usize) -> Result<Vec<f32>> {
    let parts: Option<Vec<f32>> = s
        .split(':')
        .map(|p| p.trim().parse::<f32>().ok().filter(|v| v.is_finite()))
        .collect();
    let Some(parts) = parts else {
        bail!("{flag}: expected START:END:STEP such as {example}, or one number; got {s:?}")
    };
    match parts[..] {
        [one] => Ok(vec![one]),
        [start, end, step] => {
            ensure!(step > 0.0, "{flag}: STEP must be > 0, got {step} in {s:?}");
            ensure!(end >= start, "{flag}: expected START ≤ END, got {s:?}");
            let n = ((end - start) / step + 1e-4).floor() + 1.0;
            ensure!(
                n <= max as f32,
                "{flag}: {s:?} gives {n} values; at most {max} are allowed"
            );
            Ok((0..n as usize).map(|k| start + k as f32 * step).collect())
        }
        _ => bail!("{flag}: expected START:END:STEP such as {example}, or one number; got {s:?}"),
    }
}

/// `-o OUT` and `--format`, each error naming the flag its value came from, in the order of
/// `OutputSpec::parse`: the format, the name, the format against the name, the folder.
pub fn parse_output(out: &str, format: Option<&str>) -> Result<tnvs::encode::spec::OutputSpec> {
    let format = format
        .map(tnvs::encode::spec::Format::parse)
        .transpose()
        .context("--format")?;
    ensure!(
        out != "-" || format.is_some(),
        "-o -: writing to standard output needs --format gif, mp4 or png"
    );
    let output = tnvs::encode::spec::OutputSpec::from_name(out, format).context("-o")?;
    if let Some(f) = format {
        ensure!(
            output.agrees_with(f),
            "--format {}: does not match the output {out} (--format is for -o -)",
            f.name()
        );
    }
    output.check_target().context("-o")?;
    Ok(output)
}

/// `--env-rotate`: `auto`, `off`, or `YAW[,PITCH,ROLL]` degrees (finite; pitch and roll
/// within ±90°).
pub fn parse_env_rotate(s: &str) -> Result<EnvRotate> {
    match s.trim() {
        "auto" => return Ok(EnvRotate::Auto),
        "off" => return Ok(EnvRotate::Off),
        _ => {}
    }
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .with_context(|| {
            format!("--env-rotate: expected auto, off or YAW[,PITCH,ROLL] in degrees, got {s:?}")
        })?;
    anyhow::ensure!(
        matches!(v.len(), 1 | 3) && v.iter().skip(1).all(|a| a.abs() <= 90.0),
        "--env-rotate: expected YAW or YAW,PITCH,ROLL (pitch and roll within ±90°), got {s:?}"
    );
    let r = tnvs::envmap::align::Rotation {
        yaw_deg: v[0],
        pitch_deg: *v.get(1).unwrap_or(&0.0),
        roll_deg: *v.get(2).unwrap_or(&0.0),
    };
    Ok(EnvRotate::Given(r))
}

/// How the photo's map is lined up with the photo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EnvRotate {
    /// Found from the photo's background (`tnvs::envmap::align`).
    Auto,
    Off,
    Given(tnvs::envmap::align::Rotation),
}

/// Parses `--ior`: one value, a comma-separated list, or `START:END:STEP`, each checked by
/// [`Ior::new`].
pub fn parse_iors(s: &str) -> Result<Vec<Ior>> {
    let v = if s.contains(',') {
        s.split(',')
            .map(|p| {
                p.trim().parse::<f32>().map_err(|_| {
                    anyhow::anyhow!("--ior: expected numbers such as 1.3,1.5,1.7; got {s:?}")
                })
            })
            .collect::<Result<Vec<_>>>()?
    } else {
        parse_range("--ior", s, "1.2:1.8:0.1", MAX_FRAMES)?
    };
    v.into_iter().map(|ior| Ior::new(ior).flagged()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_ranges_and_iors_parse_and_bad_ones_name_their_flag() {
        assert_eq!(parse_size("--size", "480x360").unwrap(), (480, 360));
        assert_eq!(parse_size("--size", "4×3").unwrap(), (4, 3));
        for bad in ["0x5", "480", "x", "16385x2", "-1x2"] {
            let e = format!("{:#}", parse_size("--size", bad).unwrap_err());
            assert!(
                e.contains("--size") && e.contains("1 to 16384"),
                "{bad}: {e}"
            );
        }
        assert_eq!(
            parse_range("--views", "-1:1:1", "-9:9:1", 10).unwrap(),
            vec![-1.0, 0.0, 1.0]
        );
        assert_eq!(
            parse_range("--views", "3", "-9:9:1", 10).unwrap(),
            vec![3.0]
        );
        for bad in ["1:0:1", "0:1:0", "0:100:1", "a:b:c", "1:2", "inf"] {
            let e = format!(
                "{:#}",
                parse_range("--views", bad, "-9:9:1", 10).unwrap_err()
            );
            assert!(e.contains("--views"), "{bad}: {e}");
        }
        assert_eq!(
            parse_iors("1.3,1.5").unwrap(),
            vec![Ior::new(1.3).unwrap(), Ior::new(1.5).unwrap()]
        );
        assert!(parse_iors("0.5").is_err() && parse_iors("1.3,x").is_err());
        let e = format!("{:#}", parse_iors("0.5").unwrap_err());
        assert!(
            e.starts_with("--ior: expected a refractive index in [1, 5]"),
            "{e}"
        );
    }

    #[test]
    fn the_output_and_its_format_name_the_flag_of_each_value() {
        let cases: [(&str, Option<&str>, &str); 5] = [
            ("-", None, "-o -: writing to standard output needs --format"),
            (
                "-",
                Some("webm"),
                "--format: output format: expected gif, mp4 or png",
            ),
            (
                "a.gif",
                Some("mp4"),
                "--format mp4: does not match the output a.gif",
            ),
            ("a.bmp", None, "-o: a.bmp: unknown output extension .bmp"),
            ("", None, "-o: the output is empty"),
        ];
        for (out, format, want) in cases {
            let e = format!("{:#}", parse_output(out, format).unwrap_err());
            assert!(e.starts_with(want), "{out:?} {format:?}: {e}");
        }
        assert_eq!(
            parse_output("-", Some("gif")).unwrap(),
            tnvs::encode::spec::OutputSpec::Stdout(tnvs::encode::spec::Format::Gif)
        );
    }
}
