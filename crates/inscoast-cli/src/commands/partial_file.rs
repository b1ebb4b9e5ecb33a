//! The file of a partial result (`--run-range A..B --partial FILE`), one layout for the
//! `campaign` and the `integrity` partials: postcard of the kind's format line, the tool
//! that wrote it, then the body. A file that does not decode is "not a partial"; one of
//! another format line (same layout, other version) is refused with both lines. Every
//! refusal is one line naming the file given to `--merge`.

use super::tool_name;
use anyhow::{Context as _, Result, anyhow, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// One kind of partial file.
pub struct PartialKind {
    /// The format line: names the layout of the body and its version.
    pub format: &'static str,
    /// The command that writes this kind, as the refusal of another file names it.
    pub writer: &'static str,
}

/// A partial file as read: the tool that wrote it and its body.
pub struct Loaded<T> {
    /// Name and version of the binary that wrote the file.
    pub tool: String,
    /// What the kind stores.
    pub body: T,
}

/// The envelope as written (postcard has no framing of its own: the fields follow in order).
#[derive(Serialize)]
struct Envelope<'a, T> {
    format: &'a str,
    tool: &'a str,
    body: &'a T,
}

impl PartialKind {
    /// The bytes of a partial file holding `body`, written by this binary.
    pub fn encode<T: Serialize>(&self, body: &T) -> Result<Vec<u8>> {
        let envelope = Envelope {
            format: self.format,
            tool: &tool_name(),
            body,
        };
        postcard::to_stdvec(&envelope).context("--partial")
    }

    /// Reads a partial file of this kind given to `--merge`.
    pub fn read<T: DeserializeOwned>(&self, path: &Path) -> Result<Loaded<T>> {
        let shown = path.display();
        let bytes = std::fs::read(path).with_context(|| format!("--merge {shown}"))?;
        let not_partial =
            |e: postcard::Error| anyhow!("--merge {shown}: not a partial of {} ({e})", self.writer);
        let (format, tool, body) =
            postcard::from_bytes::<(String, String, T)>(&bytes).map_err(not_partial)?;
        if format != self.format {
            bail!(
                "--merge {shown}: format {format:?}, expected {:?}",
                self.format
            );
        }
        Ok(Loaded { tool, body })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KIND: PartialKind = PartialKind {
        format: "test partial 1",
        writer: "`the test`",
    };

    fn scratch(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!(
            "inscoast-partial-file-{name}-{}",
            std::process::id()
        ));
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn a_body_reads_back_bit_for_bit_with_its_tool() {
        let body = (
            vec![0.1_f64, f64::MIN_POSITIVE, -0.0],
            "x".to_string(),
            7_u64,
        );
        let path = scratch("roundtrip", &KIND.encode(&body).unwrap());
        let back: Loaded<(Vec<f64>, String, u64)> = KIND.read(&path).unwrap();
        assert_eq!(back.tool, tool_name());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.body.0), bits(&body.0));
        assert_eq!((back.body.1, back.body.2), (body.1, body.2));
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn another_format_a_truncated_file_and_text_are_refused_in_one_line() {
        let other = PartialKind {
            format: "test partial 2",
            writer: KIND.writer,
        };
        let mut cut = KIND.encode(&vec![1.0_f64; 8]).unwrap();
        cut.truncate(cut.len() - 3);
        let cases = [
            (
                "other",
                other.encode(&vec![1.0_f64]).unwrap(),
                "format \"test partial 2\", expected \"test partial 1\"",
            ),
            ("cut", cut, "not a partial of `the test`"),
            (
                "text",
                b"{\"estimates\": []}".to_vec(),
                "not a partial of `the test`",
            ),
        ];
        for (name, bytes, needle) in cases {
            let path = scratch(name, &bytes);
            let e = format!("{:#}", KIND.read::<Vec<f64>>(&path).err().unwrap());
            assert!(
                e.starts_with(&format!("--merge {}: ", path.display())),
                "{e}"
            );
            assert!(e.contains(needle), "{name}: {e}");
            assert_eq!(e.lines().count(), 1, "{e}");
            let _ = std::fs::remove_file(path);
        }
    }
}
