//! Reading the text files a run is described by (std): a URDF, a scenario, a settings file
//! or a CSV time series. Only a regular file of bounded size is read, never a FIFO, device
//! or directory, which could block or never end, nor a file that could exhaust memory.

use std::io::Read;
use std::path::Path;

/// The largest text file read [bytes]: far above any robot description or settings file.
pub const MAX_TEXT_BYTES: u64 = 256 << 20;

/// The text of `file`: a regular file of at most [`MAX_TEXT_BYTES`], valid UTF-8.
///
/// A directory (or a FIFO, a device) is refused rather than read:
///
/// ```
/// # use model::file::read_text;
/// let dir = std::env::temp_dir().join(format!("model-doc-read-text-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let file = dir.join("robot.urdf");
/// std::fs::write(&file, "<robot name=\"r\"/>").unwrap();
/// assert_eq!(read_text(&file).unwrap(), "<robot name=\"r\"/>");
/// let err = read_text(&dir).unwrap_err();
/// assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
/// std::fs::remove_dir_all(&dir).unwrap();
/// ```
///
/// # Errors
/// The operating system's error; `InvalidInput` for a file that is not regular, or larger
/// than [`MAX_TEXT_BYTES`]; `InvalidData` for one that is not UTF-8.
pub fn read_text(file: &Path) -> std::io::Result<String> {
    let meta = std::fs::metadata(file)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let too_big = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("larger than {MAX_TEXT_BYTES} bytes"),
        )
    };
    if meta.len() > MAX_TEXT_BYTES {
        return Err(too_big());
    }
    let mut text = String::new();
    // The file may grow after the size was read: read one byte beyond the bound at most.
    std::fs::File::open(file)?
        .take(MAX_TEXT_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_TEXT_BYTES {
        return Err(too_big());
    }
    Ok(text)
}
