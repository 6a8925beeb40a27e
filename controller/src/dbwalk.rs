//! A structural check of an LMDB data file's trees, before LMDB maps it.
//!
//! LMDB reads its pages straight from the memory map and trusts every field it finds
//! there: a node's offset in its page, a key size, a data size, a child page number is
//! used as it is. One damaged field (a flipped bit in a page header or a node) sends
//! LMDB's C code outside the page or outside the map, and the process dies of a
//! segmentation fault, with no error naming anything; a child page number damaged into
//! another page that happens to be valid (a stale copy of an older tree, kept free for
//! reuse) reads that page as if it were the current one, and LMDB, trusting it, later
//! writes over pages still in use. So [`crate::dbfile::check`] has every page the newest
//! meta page reaches read here with plain file I/O, and checked, before the database is
//! opened; a damaged file is refused with the page and what is wrong with it named.
//!
//! The trees walked are the free list, the main table and every table named in it (its
//! leaf nodes with a sub-database record). Every page reached:
//!
//! * lies between the meta pages and the last page the meta page names, and its header
//!   names it (its page number is its place in the file);
//! * is reached once: by one parent, in one tree, and not listed free;
//! * is a branch page above its tree's depth and a leaf page at it, its node array and
//!   free space consistent (`16 + 2·n = lower ≤ upper ≤ page size`, at least one node);
//! * holds nodes that lie in its node area at even offsets, each whole (header, key and
//!   inline data inside the page) and none overlapping another;
//! * holds keys in strictly increasing order, within the bounds its parent's keys set;
//! * points (leaf nodes with big data) to overflow pages that are overflow pages, long
//!   enough for the data, inside the file.
//!
//! Each tree's counts (depth, branch, leaf and overflow pages, entries) must agree with
//! its record, the free list's entries must list pages in the file, each once, none of
//! them in use, and every page of the file up to the last must be either in use or free
//! (the accounting LMDB itself audits in its debug builds). The status database's
//! tables are plain ones (no duplicate keys, no integer or reversed keys): a table
//! record claiming otherwise, a duplicate-data node or a main-table entry that is not a
//! table is refused as damage too.
//!
//! The layout read is LMDB's on-disk format 1 of a 64-bit build, which every LMDB 0.9
//! writes: a 16-byte page header (`mp_pgno` u64, `mp_pad` u16, `mp_flags` u16,
//! `mp_lower` u16, `mp_upper` u16, or the overflow page count as a u32 at 12), then the
//! u16 node offsets; a node is `mn_lo`, `mn_hi`, `mn_flags`, `mn_ksize` (u16 each), the
//! key, then the data (a leaf's) or nothing (a branch's child page number is
//! `lo | hi << 16 | flags << 32`); a sub-database record (`MDB_db`) is 48 bytes.

use std::cmp::Ordering;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

/// `P_INVALID`: the root of an empty tree.
pub const P_INVALID: u64 = u64::MAX;
/// Bytes of a tree's record (`MDB_db`).
pub const TREE_BYTES: usize = 48;
/// Bytes of a page header.
const HEADER: usize = 16;
/// Bytes of a node header.
const NODE: usize = 8;
/// Page flags.
const P_BRANCH: u16 = 0x01;
const P_LEAF: u16 = 0x02;
const P_OVERFLOW: u16 = 0x04;
/// Leaf node flags: the data is on overflow pages, a sub-database record, duplicates.
const F_BIGDATA: u16 = 0x01;
const F_SUBDATA: u16 = 0x02;
const F_DUPDATA: u16 = 0x04;
/// Pages 0 and 1 are the meta pages.
const NUM_METAS: u64 = 2;
/// The deepest tree LMDB's cursors can walk (`CURSOR_STACK`).
const MAX_DEPTH: u16 = 32;

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// A tree's record (`MDB_db`): in the meta page for the free list and the main table, in
/// a main-table leaf node for a named table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tree {
    /// `md_flags`: the table's key and data options (0 for a plain table).
    pub flags: u16,
    /// Levels of pages (0 when empty).
    pub depth: u16,
    /// Branch pages.
    pub branch_pages: u64,
    /// Leaf pages.
    pub leaf_pages: u64,
    /// Overflow pages.
    pub overflow_pages: u64,
    /// Leaf nodes (records).
    pub entries: u64,
    /// Root page, [`P_INVALID`] when empty.
    pub root: u64,
}

impl Tree {
    /// Reads a record (`md_pad` u32, `md_flags` u16, `md_depth` u16, then five u64).
    pub fn parse(b: &[u8; TREE_BYTES]) -> Tree {
        Tree {
            flags: u16_at(b, 4),
            depth: u16_at(b, 6),
            branch_pages: u64_at(b, 8),
            leaf_pages: u64_at(b, 16),
            overflow_pages: u64_at(b, 24),
            entries: u64_at(b, 32),
            root: u64_at(b, 40),
        }
    }
}

/// What a walk found in a sound file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Walked {
    /// The named tables, in key order.
    pub tables: Vec<String>,
    /// Pages in the trees (branch, leaf and overflow pages of every tree).
    pub in_use: u64,
    /// Pages the free list lists.
    pub free: u64,
}

/// What a page was reached as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Branch,
    Leaf,
    Overflow,
    Free,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::Branch => "a branch page",
            Kind::Leaf => "a leaf page",
            Kind::Overflow => "an overflow page",
            Kind::Free => "a page listed free",
        }
    }
}

/// What a tree is, for its checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Keys are transaction ids (8-byte integers), data lists of free pages.
    FreeList,
    /// Every leaf node is a named table's record.
    Main,
    /// A named table: plain keys and data.
    Table,
}

/// Pages and entries counted in one tree.
#[derive(Debug, Default)]
struct Counts {
    branch: u64,
    leaf: u64,
    overflow: u64,
    entries: u64,
}

/// One tree being walked.
struct Walking<'a> {
    /// Index into [`Walker::names`].
    owner: usize,
    role: Role,
    depth: u16,
    counts: Counts,
    /// Leaf nodes' keys and data (the data of overflow pages read), when kept.
    keep: Option<&'a mut Vec<(Vec<u8>, Vec<u8>)>>,
}

/// The walk of one file: what reached each page so far.
struct Walker<'f> {
    file: &'f File,
    page_size: usize,
    last: u64,
    /// Who reached each page: an index into `names` and as what.
    owners: Vec<Option<(usize, Kind)>>,
    /// "the free list", "the main table", "table `fpu`", …
    names: Vec<String>,
}

impl Walker<'_> {
    fn read(&self, pgno: u64, pages: u64) -> Result<Vec<u8>, String> {
        let mut buf = vec![0; self.page_size * pages as usize];
        let mut f = self.file;
        f.seek(SeekFrom::Start(pgno * self.page_size as u64))
            .and_then(|_| f.read_exact(&mut buf))
            .map_err(|e| format!("page {pgno}: cannot read it: {e}"))?;
        Ok(buf)
    }

    /// Marks `pgno` as reached by `owner` as `kind`, refusing a page outside the trees'
    /// range or reached before.
    fn claim(&mut self, pgno: u64, owner: usize, kind: Kind, from: &str) -> Result<(), String> {
        let what = format!("{} of {}", kind.word(), self.names[owner]);
        if pgno < NUM_METAS {
            return Err(format!("{from} names page {pgno}, a meta page, as {what}"));
        }
        if pgno > self.last {
            return Err(format!(
                "{from} names page {pgno} as {what}, past the last page in use ({})",
                self.last
            ));
        }
        if let Some((o, k)) = self.owners[pgno as usize] {
            return Err(format!(
                "page {pgno} is reached twice: as {} of {} and, from {from}, as {what}",
                k.word(),
                self.names[o]
            ));
        }
        self.owners[pgno as usize] = Some((owner, kind));
        Ok(())
    }

    /// Walks one tree from its record, checking its counts against the record.
    fn tree(
        &mut self,
        owner: usize,
        role: Role,
        tree: &Tree,
        keep: Option<&mut Vec<(Vec<u8>, Vec<u8>)>>,
    ) -> Result<(), String> {
        let name = self.names[owner].clone();
        if role != Role::FreeList && tree.flags != 0 {
            return Err(format!(
                "{name}: its record has flags {:#06x}; the status database's tables are plain ones (flags 0)",
                tree.flags
            ));
        }
        if tree.root == P_INVALID {
            let counts = [
                u64::from(tree.depth),
                tree.branch_pages,
                tree.leaf_pages,
                tree.overflow_pages,
                tree.entries,
            ];
            if counts != [0; 5] {
                return Err(format!(
                    "{name}: its record has no root page but depth {}, {} branch, {} leaf, {} overflow pages and {} entries",
                    tree.depth,
                    tree.branch_pages,
                    tree.leaf_pages,
                    tree.overflow_pages,
                    tree.entries
                ));
            }
            return Ok(());
        }
        if tree.depth == 0 || tree.depth > MAX_DEPTH {
            return Err(format!(
                "{name}: its record has root page {} and depth {} (1 to {MAX_DEPTH})",
                tree.root, tree.depth
            ));
        }
        let mut w = Walking {
            owner,
            role,
            depth: tree.depth,
            counts: Counts::default(),
            keep,
        };
        self.page(
            &mut w,
            tree.root,
            1,
            None,
            None,
            &format!("{name}'s record"),
        )?;
        let c = &w.counts;
        let found = [c.branch, c.leaf, c.overflow, c.entries];
        let recorded = [
            tree.branch_pages,
            tree.leaf_pages,
            tree.overflow_pages,
            tree.entries,
        ];
        if found != recorded {
            return Err(format!(
                "{name}: its pages hold {} branch, {} leaf, {} overflow pages and {} entries, its record says {}, {}, {} and {}",
                c.branch,
                c.leaf,
                c.overflow,
                c.entries,
                tree.branch_pages,
                tree.leaf_pages,
                tree.overflow_pages,
                tree.entries
            ));
        }
        Ok(())
    }

    /// Checks page `pgno` at `level` (1 at the root) of the tree `w`, whose keys must lie
    /// in `lo..hi`, and every page below it.
    fn page(
        &mut self,
        w: &mut Walking,
        pgno: u64,
        level: u16,
        lo: Option<&[u8]>,
        hi: Option<&[u8]>,
        from: &str,
    ) -> Result<(), String> {
        let leaf = level == w.depth;
        let kind = if leaf { Kind::Leaf } else { Kind::Branch };
        self.claim(pgno, w.owner, kind, from)?;
        let p = self.read(pgno, 1)?;
        let psize = self.page_size;
        let name = &self.names[w.owner];
        let here = format!(
            "{name}: page {pgno} ({} at level {level} of {})",
            if leaf { "leaf" } else { "branch" },
            w.depth
        );
        let bad = |what: String| Err(format!("{here}: {what}"));
        let named = u64_at(&p, 0);
        if named != pgno {
            return bad(format!("its header names page {named}"));
        }
        let flags = u16_at(&p, 10);
        let want = if leaf { P_LEAF } else { P_BRANCH };
        if flags != want {
            return bad(format!(
                "its flags are {flags:#06x}, not those of {} ({want:#06x})",
                kind.word()
            ));
        }
        let lower = usize::from(u16_at(&p, 12));
        let upper = usize::from(u16_at(&p, 14));
        if lower < HEADER || !(lower - HEADER).is_multiple_of(2) || lower > upper || upper > psize {
            return bad(format!(
                "its lower bound {lower} and upper bound {upper} are not 16 + 2 per node ≤ lower ≤ upper ≤ {psize}"
            ));
        }
        let n = (lower - HEADER) / 2;
        if n == 0 {
            return bad("it holds no node".into());
        }
        let mut extents = Vec::with_capacity(n);
        let mut keys: Vec<&[u8]> = Vec::with_capacity(n);
        let mut children = Vec::new();
        for i in 0..n {
            let at = usize::from(u16_at(&p, HEADER + 2 * i));
            if at < upper || !at.is_multiple_of(2) || at + NODE > psize {
                return bad(format!(
                    "node {i} is at offset {at}, not at an even offset inside its nodes' area {upper}..{psize}"
                ));
            }
            let (nlo, nhi, nflags) = (u16_at(&p, at), u16_at(&p, at + 2), u16_at(&p, at + 4));
            let ksize = usize::from(u16_at(&p, at + 6));
            let key_end = at + NODE + ksize;
            if key_end > psize {
                return bad(format!(
                    "node {i} at offset {at}: its {ksize}-byte key runs past the page's end"
                ));
            }
            let key = &p[at + NODE..key_end];
            let end = if leaf {
                let size = usize::from(nlo) | usize::from(nhi) << 16;
                let allowed = match w.role {
                    Role::Main => nflags == F_SUBDATA,
                    Role::FreeList | Role::Table => nflags & !F_BIGDATA == 0,
                };
                if !allowed {
                    return bad(format!(
                        "node {i} at offset {at} has flags {nflags:#06x}{}",
                        match w.role {
                            Role::Main if nflags & F_SUBDATA == 0 =>
                                ": the main table holds only tables",
                            _ if nflags & F_DUPDATA != 0 =>
                                ": duplicate data, which the status database never writes",
                            _ => "",
                        }
                    ));
                }
                let inline = if nflags & F_BIGDATA != 0 { 8 } else { size };
                let end = key_end + inline;
                if end > psize {
                    return bad(format!(
                        "node {i} at offset {at}: its {ksize}-byte key and {inline}-byte data run past the page's end"
                    ));
                }
                if w.role == Role::Main && size != TREE_BYTES {
                    return bad(format!(
                        "node {i} at offset {at}: a table record of {size} bytes, not {TREE_BYTES}"
                    ));
                }
                let data = if nflags & F_BIGDATA != 0 {
                    let first = u64_at(&p, key_end);
                    let from = format!("{here}, node {i}");
                    self.overflow(w, first, size, &from)?
                } else {
                    w.keep.is_some().then(|| p[key_end..end].to_vec())
                };
                if let (Some(keep), Some(data)) = (w.keep.as_deref_mut(), data) {
                    keep.push((key.to_vec(), data));
                }
                end
            } else {
                children.push(u64::from(nlo) | u64::from(nhi) << 16 | u64::from(nflags) << 32);
                key_end
            };
            extents.push((at, end, i));
            keys.push(key);
        }
        extents.sort_unstable();
        for pair in extents.windows(2) {
            let ((a, a_end, i), (b, _, j)) = (pair[0], pair[1]);
            if a_end > b {
                return bad(format!(
                    "node {i} at offset {a} runs into node {j} at offset {b}"
                ));
            }
        }
        // A branch page's first key is not used (its child holds the keys from `lo`).
        let first = usize::from(!leaf);
        let integer = w.role == Role::FreeList;
        for (i, key) in keys.iter().enumerate().skip(first) {
            if integer && key.len() != 8 {
                return bad(format!(
                    "node {i}: a {}-byte key, not a transaction id's 8",
                    key.len()
                ));
            }
            let cmp = |a: &[u8], b: &[u8]| compare(integer, a, b);
            if i > first && cmp(keys[i - 1], key) != Ordering::Less {
                return bad(format!(
                    "node {i}: its key {} does not follow node {}'s {}",
                    shown(key),
                    i - 1,
                    shown(keys[i - 1])
                ));
            }
            if lo.is_some_and(|lo| cmp(key, lo) == Ordering::Less)
                || hi.is_some_and(|hi| cmp(key, hi) != Ordering::Less)
            {
                return bad(format!(
                    "node {i}: its key {} lies outside the range its parent gives the page ({} to {})",
                    shown(key),
                    lo.map_or("the first".into(), shown),
                    hi.map_or("the last".into(), shown)
                ));
            }
        }
        if leaf {
            w.counts.leaf += 1;
            w.counts.entries += n as u64;
            return Ok(());
        }
        w.counts.branch += 1;
        for (i, &child) in children.iter().enumerate() {
            let from = format!("{here}, node {i}");
            let child_lo = if i == 0 { lo } else { Some(keys[i]) };
            let child_hi = keys.get(i + 1).copied().or(hi);
            self.page(w, child, level + 1, child_lo, child_hi, &from)?;
        }
        Ok(())
    }

    /// Checks and claims the overflow pages from `first` holding `size` bytes; returns
    /// the bytes when the tree keeps its data.
    fn overflow(
        &mut self,
        w: &mut Walking,
        first: u64,
        size: usize,
        from: &str,
    ) -> Result<Option<Vec<u8>>, String> {
        self.claim(first, w.owner, Kind::Overflow, from)?;
        let p = self.read(first, 1)?;
        let here = format!("{}: overflow page {first}", self.names[w.owner]);
        let named = u64_at(&p, 0);
        let flags = u16_at(&p, 10);
        let pages = u64::from(u32_at(&p, 12));
        if named != first || flags != P_OVERFLOW {
            return Err(format!(
                "{here}: its header names page {named} with flags {flags:#06x}, not an overflow page ({P_OVERFLOW:#06x})"
            ));
        }
        let room = (pages as usize).saturating_mul(self.page_size);
        if pages == 0 || first.saturating_add(pages - 1) > self.last || HEADER + size > room {
            return Err(format!(
                "{here}: a run of {pages} pages, for {size} bytes of data, in a file whose last page is {}",
                self.last
            ));
        }
        for k in 1..pages {
            self.claim(first + k, w.owner, Kind::Overflow, &here)?;
        }
        w.counts.overflow += pages;
        if w.keep.is_none() {
            return Ok(None);
        }
        let all = self.read(first, pages)?;
        Ok(Some(all[HEADER..HEADER + size].to_vec()))
    }
}

/// LMDB's order of keys: bytes compared as `memcmp` does (a prefix first), or (the free
/// list) native 8-byte integers.
fn compare(integer: bool, a: &[u8], b: &[u8]) -> Ordering {
    if integer && a.len() == 8 && b.len() == 8 {
        u64_at(a, 0).cmp(&u64_at(b, 0))
    } else {
        a.cmp(b)
    }
}

/// A key for a message: as text when it is printable, else in hex.
fn shown(key: &[u8]) -> String {
    match std::str::from_utf8(key) {
        Ok(s) if !s.chars().any(char::is_control) => format!("{s:?}"),
        _ => {
            let hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
            format!("0x{hex}")
        }
    }
}

/// Checks the trees of `file` as its newest meta page describes them: page size, last
/// page in use, transaction id, the free list's and the main table's records. The file
/// must hold every page up to `last_page` (checked by [`crate::dbfile::check`] first).
/// The error names the tree, the page and what is wrong.
pub fn walk(
    file: &File,
    page_size: u64,
    last_page: u64,
    txn: u64,
    free: &Tree,
    main: &Tree,
) -> Result<Walked, String> {
    let pages = last_page
        .checked_add(1)
        .and_then(|n| usize::try_from(n).ok())
        .ok_or_else(|| format!("its last page {last_page} is not a page number"))?;
    let mut walker = Walker {
        file,
        page_size: page_size as usize,
        last: last_page,
        owners: vec![None; pages],
        names: vec!["the free list".into(), "the main table".into()],
    };
    let mut free_lists = Vec::new();
    walker.tree(0, Role::FreeList, free, Some(&mut free_lists))?;
    let mut tables = Vec::new();
    walker.tree(1, Role::Main, main, Some(&mut tables))?;
    let mut names = Vec::new();
    for (name, record) in &tables {
        let shown = String::from_utf8_lossy(name).into_owned();
        let tree = Tree::parse(record[..].try_into().expect("checked: 48 bytes"));
        walker.names.push(format!("table `{shown}`"));
        let owner = walker.names.len() - 1;
        walker.tree(owner, Role::Table, &tree, None)?;
        names.push(shown);
    }
    let mut free_pages = 0;
    for (key, list) in &free_lists {
        let freed_by = u64_at(key, 0);
        let from = format!("the free list's entry of transaction {freed_by}");
        if freed_by > txn {
            return Err(format!(
                "{from}: after the last transaction ({txn}): a damaged free list"
            ));
        }
        let n = if list.len() >= 8 {
            u64_at(list, 0)
        } else {
            u64::MAX
        };
        if n.checked_add(1).and_then(|m| m.checked_mul(8)) != Some(list.len() as u64) {
            return Err(format!(
                "{from}: {} bytes, not a count and that many page numbers",
                list.len()
            ));
        }
        for k in 1..=n as usize {
            walker.claim(u64_at(list, 8 * k), 0, Kind::Free, &from)?;
        }
        free_pages += n;
    }
    let lost: Vec<String> = (NUM_METAS as usize..pages)
        .filter(|&p| walker.owners[p].is_none())
        .map(|p| p.to_string())
        .collect();
    if !lost.is_empty() {
        let n = lost.len();
        let some: Vec<&str> = lost.iter().take(8).map(String::as_str).collect();
        return Err(format!(
            "{n} page{} ({}{}) neither in a tree nor listed free: a tree or the free list that held {} is damaged",
            if n == 1 { " is" } else { "s are" },
            some.join(", "),
            if n > some.len() { ", …" } else { "" },
            if n == 1 { "it" } else { "them" }
        ));
    }
    Ok(Walked {
        tables: names,
        in_use: pages as u64 - NUM_METAS - free_pages,
        free: free_pages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::{Counters, FpuRecord, HealthEntry, Interval, StatusDb};
    use std::path::{Path, PathBuf};

    const PAGE: usize = 4096;

    /// A small status database: three FPU records (one with a waveform long enough for
    /// overflow pages), health entries, a calibration table, written in several
    /// transactions so the free list holds pages.
    fn small(dir: &Path) -> PathBuf {
        let db = StatusDb::open(dir).unwrap();
        let records: Vec<FpuRecord> = ["S00001", "S00002", "S00003"]
            .iter()
            .map(|s| FpuRecord::new(s, -180.0, 0.0))
            .collect();
        db.put(&records).unwrap();
        let long: Vec<[i32; 2]> = (0..600).map(|k| [k, -k]).collect();
        db.before_move(&[("S00002", Interval::at(-170.0), Interval::at(10.0), &long)])
            .unwrap();
        for t in 0..5 {
            db.log_health(
                "S00001",
                &HealthEntry {
                    at_s: t,
                    event: format!("datum {t}"),
                    counters: Counters::default(),
                },
            )
            .unwrap();
        }
        let table = planner::model::calibration::FpuCalibration {
            arms: [
                planner::model::calibration::ArmTable {
                    knots: vec![-180.0, 159.0],
                    values: vec![0.0, 0.1],
                },
                planner::model::calibration::ArmTable {
                    knots: vec![-179.0, 141.0],
                    values: vec![0.1, 0.0],
                },
            ],
        };
        db.put_calibration("S00003", &table, [0.01, 0.02], [9, 9], 1.0)
            .unwrap();
        drop(db);
        dir.join("data.mdb")
    }

    /// The newest meta page's fields: page size, last page, txn, free and main trees.
    fn meta(bytes: &[u8]) -> (u64, u64, Tree, Tree) {
        let m = |p: usize| {
            let b = &bytes[p * PAGE..];
            let tree = |at: usize| Tree::parse(b[at..at + TREE_BYTES].try_into().unwrap());
            (u64_at(b, 136), u64_at(b, 144), tree(40), tree(88))
        };
        let (a, b) = (m(0), m(1));
        if b.1 > a.1 { b } else { a }
    }

    /// The walk of the file's bytes (written to a file in `dir`).
    fn walk_bytes(dir: &Path, bytes: &[u8]) -> Result<Walked, String> {
        let path = dir.join("copy.mdb");
        std::fs::write(&path, bytes).unwrap();
        let (last, txn, free, main) = meta(bytes);
        walk(
            &File::open(&path).unwrap(),
            PAGE as u64,
            last,
            txn,
            &free,
            &main,
        )
    }

    /// The root page of a named table.
    fn root_of(bytes: &[u8], table: &str) -> (usize, usize) {
        let (_, _, _, main) = meta(bytes);
        let p = &bytes[main.root as usize * PAGE..][..PAGE];
        let n = (usize::from(u16_at(p, 12)) - HEADER) / 2;
        for i in 0..n {
            let at = usize::from(u16_at(p, HEADER + 2 * i));
            let ksize = usize::from(u16_at(p, at + 6));
            if &p[at + NODE..at + NODE + ksize] == table.as_bytes() {
                let record = at + NODE + ksize;
                let tree = Tree::parse(p[record..record + TREE_BYTES].try_into().unwrap());
                // (The page of the table's record, and the record's offset in the file.)
                return (tree.root as usize, main.root as usize * PAGE + record);
            }
        }
        panic!("no table {table}")
    }

    /// The offset in the file of node `i` of page `page`.
    fn node(bytes: &[u8], page: usize, i: usize) -> usize {
        let p = page * PAGE;
        p + usize::from(u16_at(bytes, p + HEADER + 2 * i))
    }

    #[test]
    fn a_sound_database_walks_through() {
        let dir = tempfile::tempdir().unwrap();
        let file = small(dir.path());
        let bytes = std::fs::read(&file).unwrap();
        let w = walk_bytes(dir.path(), &bytes).unwrap();
        assert_eq!(
            w.tables,
            ["calibration", "fpu", "healthlog", "quarantine", "stamp"]
        );
        assert!(w.free > 0, "{w:?}");
        assert_eq!(w.in_use + w.free + 2, (bytes.len() / PAGE) as u64);
        // And through the check before the open.
        assert!(crate::dbfile::check(&file).unwrap().is_some());
    }

    #[test]
    fn a_larger_database_with_branch_and_overflow_pages_walks_through() {
        let dir = tempfile::tempdir().unwrap();
        let mut db = StatusDb::open(dir.path()).unwrap();
        db.keep_health(20);
        let serials: Vec<String> = (0..300).map(|k| format!("S{k:05}")).collect();
        for round in 0..3 {
            let records: Vec<FpuRecord> = serials
                .iter()
                .map(|s| FpuRecord::new(s, -180.0 + round as f64, 0.0))
                .collect();
            db.put(&records).unwrap();
            for s in serials.iter().take(40) {
                db.log_health(
                    s,
                    &HealthEntry {
                        at_s: round,
                        event: "datum".into(),
                        counters: Counters::default(),
                    },
                )
                .unwrap();
            }
        }
        // Old health entries deleted (the retention), a long waveform on overflow pages
        // replaced by a shorter one that still needs them, then by a short one.
        for t in 0..25 {
            for s in serials.iter().take(8) {
                db.log_health(
                    s,
                    &HealthEntry {
                        at_s: 10 + t,
                        event: "move".into(),
                        counters: Counters::default(),
                    },
                )
                .unwrap();
            }
        }
        for n in [3000, 2000, 10, 2500] {
            let long: Vec<[i32; 2]> = (0..n).map(|k| [k, k]).collect();
            db.before_move(&[("S00007", Interval::at(0.0), Interval::at(0.0), &long)])
                .unwrap();
        }
        drop(db);
        let bytes = std::fs::read(dir.path().join("data.mdb")).unwrap();
        let w = walk_bytes(dir.path(), &bytes).unwrap();
        let (fpu_root, _) = root_of(&bytes, "fpu");
        assert_eq!(
            u16_at(&bytes, fpu_root * PAGE + 10),
            P_BRANCH,
            "the FPU table is deep enough to have a branch page"
        );
        assert!(w.in_use > 20 && w.free > 0, "{w:?}");
        // And it opens.
        StatusDb::open(dir.path()).unwrap();
    }

    /// The walk's complaint about `bytes` changed by `damage`.
    fn damaged(damage: impl FnOnce(&mut Vec<u8>)) -> String {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = std::fs::read(small(dir.path())).unwrap();
        damage(&mut bytes);
        walk_bytes(dir.path(), &bytes).unwrap_err()
    }

    #[test]
    fn a_page_header_out_of_shape_is_named() {
        // The stamp's leaf page: its lower bound below the header (a segfault in LMDB).
        let e = damaged(|b| {
            let (stamp, _) = root_of(b, "stamp");
            b[stamp * PAGE + 12] ^= 0x10;
        });
        assert!(
            e.contains("table `stamp`: page") && e.contains("lower bound 2"),
            "{e}"
        );
        // A page whose header names another.
        let e = damaged(|b| {
            let (fpu, _) = root_of(b, "fpu");
            b[fpu * PAGE] ^= 0x40;
        });
        assert!(e.contains("its header names page"), "{e}");
        // A leaf page flagged as a branch page.
        let e = damaged(|b| {
            let (fpu, _) = root_of(b, "fpu");
            b[fpu * PAGE + 10] ^= 0x03;
        });
        assert!(e.contains("not those of a leaf page"), "{e}");
    }

    #[test]
    fn a_node_outside_its_page_is_named() {
        // A node pointer moved into the free space (below the upper bound).
        let e = damaged(|b| {
            let (health, _) = root_of(b, "healthlog");
            let upper = u16_at(b, health * PAGE + 14);
            let at = health * PAGE + HEADER + 2;
            b[at..at + 2].copy_from_slice(&(upper - 2).to_le_bytes());
        });
        assert!(
            e.contains("table `healthlog`") && e.contains("node 1 is at offset"),
            "{e}"
        );
        // A data size past the page's end.
        let e = damaged(|b| {
            let (health, _) = root_of(b, "healthlog");
            let at = node(b, health, 2);
            b[at + 1] ^= 0x20;
        });
        assert!(
            e.contains("node 2") && e.contains("run past the page's end"),
            "{e}"
        );
        // Two node pointers to the same node.
        let e = damaged(|b| {
            let (health, _) = root_of(b, "healthlog");
            let at = health * PAGE + HEADER;
            b.copy_within(at..at + 2, at + 2);
        });
        assert!(e.contains("runs into node"), "{e}");
    }

    #[test]
    fn keys_out_of_order_are_named() {
        let e = damaged(|b| {
            let (fpu, _) = root_of(b, "fpu");
            let at = node(b, fpu, 0);
            b[at + NODE + 1] ^= 0x40; // "S00001" → "Sp0001"
        });
        assert!(e.contains("does not follow node 0's \"Sp0001\""), "{e}");
    }

    #[test]
    fn a_table_pointed_at_a_page_in_use_or_free_is_refused() {
        // The calibration table's root moved to the free list's page, or to a free page.
        let e = damaged(|b| {
            let (_, record) = root_of(b, "calibration");
            let (_, _, free, _) = meta(b);
            b[record + 40..record + 48].copy_from_slice(&free.root.to_le_bytes());
        });
        assert!(e.contains("is reached twice"), "{e}");
        let e = damaged(|b| {
            let (_, record) = root_of(b, "calibration");
            let (last, ..) = meta(b);
            // The highest page that is neither a meta page nor reached: a free one.
            let (_, _, free, main) = meta(b);
            let used = [free.root, main.root];
            let page = (2..=last).rev().find(|p| !used.contains(p)).unwrap();
            b[record + 40..record + 48].copy_from_slice(&page.to_le_bytes());
        });
        // (A stale copy of the table's leaf, whose entries its record does not count.)
        assert!(
            e.contains("is reached twice")
                || e.contains("neither in a tree")
                || e.contains("table `calibration`: its pages hold"),
            "{e}"
        );
        // A child number past the file's last page, or a meta page.
        let e = damaged(|b| {
            let (_, record) = root_of(b, "fpu");
            b[record + 47] ^= 0x01;
        });
        assert!(e.contains("past the last page in use"), "{e}");
        let e = damaged(|b| {
            let (_, record) = root_of(b, "fpu");
            b[record + 40..record + 48].copy_from_slice(&1u64.to_le_bytes());
        });
        assert!(e.contains("a meta page"), "{e}");
    }

    #[test]
    fn counts_and_the_free_list_must_agree() {
        let e = damaged(|b| {
            let (_, record) = root_of(b, "fpu");
            b[record + 32] ^= 0x01; // md_entries
        });
        assert!(
            e.contains("table `fpu`: its pages hold") && e.contains("entries"),
            "{e}"
        );
        // A free list that lists a page in use.
        let e = damaged(|b| {
            let (_, _, free, _) = meta(b);
            let (fpu, _) = root_of(b, "fpu");
            let at = node(b, free.root as usize, 0);
            let ksize = usize::from(u16_at(b, at + 6));
            let list = at + NODE + ksize;
            b[list + 8..list + 16].copy_from_slice(&(fpu as u64).to_le_bytes());
        });
        assert!(
            e.contains("is reached twice") && e.contains("listed free"),
            "{e}"
        );
        // An overflow page that is not one.
        let e = damaged(|b| {
            let (fpu, _) = root_of(b, "fpu");
            let at = node(b, fpu, 1); // S00002, with the long waveform
            assert_eq!(u16_at(b, at + 4), F_BIGDATA);
            let ksize = usize::from(u16_at(b, at + 6));
            let ov = u64_at(b, at + NODE + ksize) as usize;
            b[ov * PAGE + 10] ^= 0x06;
        });
        assert!(
            e.contains("overflow page") && e.contains("not an overflow page"),
            "{e}"
        );
    }

    #[test]
    fn the_open_refuses_a_damaged_file_naming_the_page() {
        let dir = tempfile::tempdir().unwrap();
        let file = small(dir.path());
        let mut bytes = std::fs::read(&file).unwrap();
        let (stamp, _) = root_of(&bytes, "stamp");
        bytes[stamp * PAGE + 12] ^= 0x10;
        std::fs::write(&file, &bytes).unwrap();
        let e = StatusDb::open(dir.path())
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains("is damaged, not opened") && e.contains(&format!("page {stamp}")),
            "{e}"
        );
    }
}
