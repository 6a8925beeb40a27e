//! A sanity check of an LMDB data file before it is mapped.
//!
//! LMDB maps `data.mdb` into memory and trusts it: a file shorter than its meta pages say
//! (a truncated copy, a full disk) makes the first read past its end a SIGBUS that kills
//! the process without a word. So before the database is opened its two meta pages are
//! read with ordinary file I/O and the file length is checked against the newest one:
//! both meta pages present with LMDB's magic and version, and every page up to its last
//! page number inside the file. An existing but empty file is refused too (LMDB would
//! silently start a fresh database, forgetting every FPU). Then every page the newest
//! meta page reaches is checked by [`crate::dbwalk`]: LMDB trusts its pages' headers and
//! nodes as it does the file's length, and a damaged one kills the process the same way.
//!
//! The layout read here is LMDB's on-disk format 1 (`MDB_meta` after a 16-byte page
//! header, 64-bit build), which every LMDB 0.9 writes.

use std::io::Read;
use std::path::Path;

/// `MDB_MAGIC`.
const MAGIC: u32 = 0xBEEF_C0DE;
/// `MDB_DATA_VERSION`.
const VERSION: u32 = 1;
/// Bytes of the page header before `MDB_meta`.
const HEADER: usize = 16;
/// Bytes of one meta page that are read: header, magic, version, address, map size,
/// two `MDB_db` of 48 bytes, last page, transaction id.
const META: usize = HEADER + 4 + 4 + 8 + 8 + 2 * 48 + 8 + 8;

/// Where `mm_dbs` (the free list's and the main table's records) begin in a meta page.
const TREES: usize = HEADER + 24;

/// What the newest meta page says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Meta {
    /// Page size (bytes).
    pub page_size: u64,
    /// Last page number in use.
    pub last_page: u64,
    /// Map size the file was written with (bytes).
    pub map_size: u64,
    /// Transaction id.
    pub txn: u64,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Reads one meta page's fields from its first [`META`] bytes.
fn parse(b: &[u8]) -> Option<Meta> {
    let at = HEADER;
    if u32_at(b, at) != MAGIC || u32_at(b, at + 4) != VERSION {
        return None;
    }
    let dbs = TREES;
    // The page size is kept in the free-list database's `md_pad`.
    let page_size = u64::from(u32_at(b, dbs));
    Some(Meta {
        page_size,
        map_size: u64_at(b, at + 16),
        last_page: u64_at(b, dbs + 96),
        txn: u64_at(b, dbs + 104),
    })
}

/// Checks `file` (an LMDB `data.mdb`) against its meta pages. `Ok(None)` when it does not
/// exist (a fresh database will be made); the error says what is wrong, in words.
pub fn check(file: &Path) -> Result<Option<Meta>, String> {
    let mut f = match std::fs::File::open(file) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read: {e}")),
    };
    let len = f.metadata().map_err(|e| e.to_string())?.len();
    if len == 0 {
        return Err("empty (0 bytes)".into());
    }
    let mut first = vec![0; META];
    f.read_exact(&mut first)
        .map_err(|_| format!("{len} bytes: shorter than one LMDB meta page"))?;
    let m0 = parse(&first).ok_or("page 0 is not an LMDB meta page (wrong magic or version)")?;
    if !(512..=65536).contains(&m0.page_size) || !m0.page_size.is_power_of_two() {
        return Err(format!("page 0 claims a page size of {}", m0.page_size));
    }
    if len < 2 * m0.page_size {
        return Err(format!(
            "{len} bytes: shorter than its two meta pages ({} bytes)",
            2 * m0.page_size
        ));
    }
    let mut second = vec![0; META];
    std::io::Seek::seek(&mut f, std::io::SeekFrom::Start(m0.page_size))
        .and_then(|_| f.read_exact(&mut second))
        .map_err(|e| e.to_string())?;
    let Some(m1) = parse(&second) else {
        return Err("page 1 is not an LMDB meta page (wrong magic or version)".into());
    };
    // LMDB writes transaction t's meta page to page t % 2, each transaction one more
    // than the last: the two pages hold consecutive ids, the even one on page 0 (both 0
    // before the first commit). Anything else is a damaged id, which would make LMDB
    // read the older tree as the newest.
    let (t0, t1) = (m0.txn, m1.txn);
    let paired = (t0, t1) == (0, 0) || (t0 % 2 == 0 && t1 % 2 == 1 && t0.abs_diff(t1) == 1);
    if !paired {
        return Err(format!(
            "its meta pages name transactions {t0} (page 0) and {t1} (page 1), not two consecutive ones: a damaged meta page"
        ));
    }
    if m0.page_size != m1.page_size {
        return Err(format!(
            "its meta pages claim page sizes {} and {}",
            m0.page_size, m1.page_size
        ));
    }
    let (meta, page) = if t1 > t0 { (m1, &second) } else { (m0, &first) };
    let needed = meta
        .last_page
        .saturating_add(1)
        .saturating_mul(meta.page_size);
    if len < needed {
        return Err(format!(
            "{len} bytes, but its meta page (transaction {}) uses pages up to {} of {} bytes: {needed} bytes; the file is truncated",
            meta.txn, meta.last_page, meta.page_size
        ));
    }
    if meta.map_size != 0 && needed > meta.map_size {
        return Err(format!(
            "its pages ({needed} bytes) exceed its own map size {}",
            meta.map_size
        ));
    }
    // Every page the meta page reaches, checked before LMDB trusts them (see
    // [`crate::dbwalk`]).
    let tree = |at: usize| {
        crate::dbwalk::Tree::parse(
            page[at..at + crate::dbwalk::TREE_BYTES]
                .try_into()
                .expect("in the meta page"),
        )
    };
    crate::dbwalk::walk(
        &f,
        meta.page_size,
        meta.last_page,
        meta.txn,
        &tree(TREES),
        &tree(TREES + crate::dbwalk::TREE_BYTES),
    )
    .map_err(|why| format!("transaction {}: {why}", meta.txn))?;
    Ok(Some(meta))
}
