//! Tests of `src/atomic.rs`.

use super::*;

#[test]
fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.png");
    std::fs::write(&target, b"old").unwrap();
    let r: Result<()> = write_atomically(&target, |tmp| {
        std::fs::write(tmp, b"half")?;
        anyhow::bail!("encoder failed")
    });
    assert!(r.is_err());
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_successful_write_replaces_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.png");
    std::fs::write(&target, b"old").unwrap();
    write_atomically(&target, |tmp| Ok(std::fs::write(tmp, b"new")?)).unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"new");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_missing_folder_is_named() {
    let e = write_atomically(Path::new("/nonexistent-tnvs-dir/x.png"), |_| Ok(())).unwrap_err();
    assert!(format!("{e:#}").contains("does not exist"), "{e:#}");
}

#[test]
fn persist_new_refuses_an_existing_target_and_cleans_up() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("000.png");
    std::fs::write(&target, b"old").unwrap();
    let tmp = TempFile::beside(&target).unwrap();
    std::fs::write(tmp.path(), b"new").unwrap();
    let e = tmp.persist_new(&target).unwrap_err();
    assert!(
        format!("{e:#}").contains("000.png: already exists"),
        "{e:#}"
    );
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn stale_temporaries_of_this_host_are_removed_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    // A process id that cannot be running: above the largest Linux allows (2^22).
    let dead = 4_999_999u32;
    let stale = dir
        .path()
        .join(format!(".a.gif.tnvs-{}-{dead}-3.tmp", host()));
    let mine = dir.path().join(format!(
        ".a.gif.tnvs-{}-{}-0.tmp",
        host(),
        std::process::id()
    ));
    let other_host = dir
        .path()
        .join(format!(".a.gif.tnvs-{}x-{dead}-3.tmp", host()));
    let plain = dir
        .path()
        .join(format!("a.gif.tnvs-{}-{dead}-3.tmp", host()));
    for p in [&stale, &mine, &other_host, &plain] {
        std::fs::write(p, b"x").unwrap();
    }
    assert_eq!(
        temporary_pid(&format!(".x.png.tnvs-{}-12-0.png", host())),
        Some(12)
    );
    assert_eq!(
        temporary_pid(".x.png.tnvs-12-0.png"),
        None,
        "a name without this host is not ours"
    );
    assert_eq!(remove_stale(dir.path()), 1);
    assert!(!stale.exists() && mine.exists() && other_host.exists() && plain.exists());
}

#[test]
fn a_temporary_name_fits_the_file_system_however_long_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let long = format!("{}.gif", "é".repeat(60) + &"a".repeat(125));
    assert_eq!(long.len(), 249);
    let tmp = TempFile::beside_with_suffix(&dir.path().join(&long), "png").unwrap();
    let name = tmp
        .path()
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(name.len() <= NAME_MAX, "{} bytes", name.len());
    assert_eq!(temporary_pid(&name), Some(std::process::id()));
    std::fs::write(tmp.path(), b"x").unwrap();
}

#[test]
fn a_dropped_temporary_is_deleted_and_unregistered() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = TempFile::beside_with_suffix(&dir.path().join("a.gif"), "png").unwrap();
    let p = tmp.path().to_path_buf();
    assert_eq!(p.extension().unwrap(), "png");
    std::fs::write(&p, b"x").unwrap();
    assert!(live().contains(&p));
    drop(tmp);
    assert!(!p.exists());
    assert!(!live().contains(&p));
}
