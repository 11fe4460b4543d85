//! How an error reaches the user: its chain of causes on one line, outermost first, joined by
//! `": "` as anyhow's `{:#}` does, but each message once. Decoders wrap an I/O error in their
//! own error type whose text *is* the I/O error's, and anyhow then prints both (`… No space
//! left on device (os error 28): No space left on device (os error 28)`); a cause whose text
//! the previous message already ends with is dropped.

/// The error's causes, each once, joined by `": "`.
pub fn chain_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !last.is_empty() && last.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        last = text;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_repeated_by_its_wrapper_is_printed_once() {
        let io = std::io::Error::from_raw_os_error(libc::ENOSPC);
        let wrapped = image::ImageError::IoError(io);
        let e = anyhow::Error::new(wrapped).context("writing out.png");
        let text = chain_text(&e);
        assert_eq!(text.matches("os error 28").count(), 1, "{text}");
        assert!(text.starts_with("writing out.png: "), "{text}");
        // Distinct causes are all kept, in order.
        let e = anyhow::anyhow!("inner").context("middle").context("outer");
        assert_eq!(chain_text(&e), "outer: middle: inner");
    }
}
