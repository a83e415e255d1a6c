//! A check of an ELF shared library before it is handed to the dynamic loader.
//!
//! The loader maps each segment the program headers describe; a segment that lies past the end
//! of a truncated file is mapped anyway and the first touch of it kills the process with SIGBUS
//! (issue 15, item 6). So before `dlopen` the header is checked (magic, class, byte order, type,
//! machine of this build), and so is every program header and the file range of every segment,
//! against the file's size. Written from the ELF specification (System V gABI), fields read by
//! their documented offsets.
//!
//! This stops truncated and foreign files; it cannot make a hostile library safe: an FMU runs in
//! the importer's process (docs/limits.md).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Largest program header table accepted (real libraries have about a dozen entries).
const MAX_PROGRAM_HEADERS: u64 = 4096;

const EI_CLASS: usize = 4;
const EI_DATA: usize = 5;
const ELFCLASS32: u8 = 1;
const ELFCLASS64: u8 = 2;
const ELFDATA2LSB: u8 = 1;
const ELFDATA2MSB: u8 = 2;
const ET_DYN: u16 = 3;
const PT_NULL: u32 = 0;

/// `e_machine` of this build's architecture, if known.
const MACHINE: Option<(u16, &str)> = if cfg!(target_arch = "x86_64") {
    Some((62, "x86-64"))
} else if cfg!(target_arch = "aarch64") {
    Some((183, "AArch64"))
} else if cfg!(target_arch = "x86") {
    Some((3, "x86"))
} else if cfg!(target_arch = "arm") {
    Some((40, "ARM"))
} else if cfg!(target_arch = "riscv64") {
    Some((243, "RISC-V"))
} else {
    None
};

/// Reads integers of the file's width and byte order from a header buffer.
struct Fields<'a> {
    bytes: &'a [u8],
    big_endian: bool,
}

impl Fields<'_> {
    fn uint(&self, at: usize, width: usize) -> u64 {
        let b = &self.bytes[at..at + width];
        let mut v = 0u64;
        for i in 0..width {
            let byte = if self.big_endian {
                b[i]
            } else {
                b[width - 1 - i]
            };
            v = (v << 8) | u64::from(byte);
        }
        v
    }
}

/// Check that `path` is an ELF shared library for this platform whose program headers and
/// segments lie within the file; `Err` says what is wrong.
pub fn check_shared_library(path: &Path) -> Result<(), String> {
    let mut file = File::open(path).map_err(|e| e.to_string())?;
    let size = file.metadata().map_err(|e| e.to_string())?.len();
    let mut header = [0u8; 64];
    let got = read_up_to(&mut file, &mut header).map_err(|e| e.to_string())?;
    if got < 4 || header[..4] != *b"\x7fELF" {
        return Err("not an ELF file (no ELF magic number)".into());
    }
    if got < 16 {
        return Err(format!(
            "truncated: the file is {size} bytes, shorter than an ELF header"
        ));
    }
    let wide = match header[EI_CLASS] {
        ELFCLASS64 => true,
        ELFCLASS32 => false,
        c => return Err(format!("unknown ELF class {c}")),
    };
    if wide != cfg!(target_pointer_width = "64") {
        return Err(format!(
            "a {}-bit library, this program is {}-bit",
            if wide { 64 } else { 32 },
            if wide { 32 } else { 64 }
        ));
    }
    let big_endian = match header[EI_DATA] {
        ELFDATA2LSB => false,
        ELFDATA2MSB => true,
        d => return Err(format!("unknown ELF byte order {d}")),
    };
    if big_endian != cfg!(target_endian = "big") {
        return Err("the library's byte order is not this machine's".into());
    }
    let header_len = if wide { 64 } else { 52 };
    if got < header_len {
        return Err(format!(
            "truncated: the file is {size} bytes, shorter than an ELF header"
        ));
    }
    let f = Fields {
        bytes: &header,
        big_endian,
    };
    let word = if wide { 8 } else { 4 };
    let e_type = f.uint(16, 2) as u16;
    if e_type != ET_DYN {
        return Err(format!(
            "ELF type {e_type} is not a shared library (ET_DYN = {ET_DYN})"
        ));
    }
    let e_machine = f.uint(18, 2) as u16;
    if let Some((machine, arch)) = MACHINE
        && e_machine != machine
    {
        return Err(format!(
            "built for ELF machine {e_machine}, this program runs on {arch} ({machine})"
        ));
    }
    // e_phoff follows e_entry; e_phentsize and e_phnum follow e_flags and e_ehsize.
    let phoff = f.uint(24 + word, word);
    let fixed = 24 + 3 * word + 4 + 2;
    let phentsize = f.uint(fixed, 2);
    let phnum = f.uint(fixed + 2, 2);
    let entry_len = if wide { 56 } else { 32 };
    if phnum == 0 {
        return Err("no program headers: nothing to load".into());
    }
    if phentsize < entry_len {
        return Err(format!(
            "program header entries of {phentsize} bytes, expected {entry_len}"
        ));
    }
    if phnum > MAX_PROGRAM_HEADERS {
        return Err(format!("{phnum} program headers is implausibly many"));
    }
    let table_end = phoff
        .checked_add(phentsize * phnum)
        .filter(|&end| end <= size)
        .ok_or_else(|| {
            format!(
                "truncated: the program headers end at byte {}, the file is {size} bytes",
                phoff.saturating_add(phentsize * phnum)
            )
        })?;
    let mut table = vec![0u8; (table_end - phoff) as usize];
    file.seek(SeekFrom::Start(phoff))
        .and_then(|_| file.read_exact(&mut table))
        .map_err(|e| e.to_string())?;
    for i in 0..phnum as usize {
        let entry = Fields {
            bytes: &table[i * phentsize as usize..],
            big_endian,
        };
        let p_type = entry.uint(0, 4) as u32;
        if p_type == PT_NULL {
            continue;
        }
        // 64-bit: type, flags, offset, vaddr, paddr, filesz; 32-bit: type, offset, vaddr,
        // paddr, filesz.
        let (offset, filesz) = if wide {
            (entry.uint(8, 8), entry.uint(32, 8))
        } else {
            (entry.uint(4, 4), entry.uint(16, 4))
        };
        match offset.checked_add(filesz) {
            Some(end) if end <= size => {}
            _ => {
                return Err(format!(
                    "truncated: segment {i} (type {p_type:#x}) covers bytes {offset}..{} of a \
                     file of {size} bytes",
                    offset.saturating_add(filesz)
                ));
            }
        }
    }
    Ok(())
}

fn read_up_to(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..])? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

#[cfg(all(test, target_os = "linux", target_pointer_width = "64"))]
mod tests {
    use super::*;

    #[test]
    fn the_test_binary_s_own_libc_passes_and_garbage_does_not() {
        let libc = [
            "/lib/x86_64-linux-gnu/libc.so.6",
            "/lib/aarch64-linux-gnu/libc.so.6",
        ]
        .into_iter()
        .map(Path::new)
        .find(|p| p.exists());
        if let Some(libc) = libc {
            check_shared_library(libc).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.so");
        std::fs::write(&p, b"\x7fELF").unwrap();
        assert!(check_shared_library(&p).unwrap_err().contains("truncated"));
        std::fs::write(&p, b"hello").unwrap();
        assert!(check_shared_library(&p).unwrap_err().contains("ELF magic"));
    }
}
