//! The static memory and timing audit of the MCU image: ELF section and symbol sizes, the
//! stack bound from `-Z emit-stack-sizes` plus a call graph decoded from the image's Thumb-2 code,
//! and the report (Markdown + JSON) with budgets and a blessed expectation per figure.
//!
//! The orchestration (building images, running them on QEMU) is `src/bin/audit.rs`.

use object::{Object, ObjectSection, ObjectSymbol, SymbolKind};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

/// Section sizes of a linked image (bytes).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Sections {
    /// `.vector_table` + `.text`.
    pub text: u64,
    /// `.rodata`.
    pub rodata: u64,
    /// `.data` (in flash and in RAM).
    pub data: u64,
    /// `.bss` + `.uninit`.
    pub bss: u64,
}

impl Sections {
    /// Flash used: code, constants and the initial values of `.data`.
    pub fn flash(&self) -> u64 {
        self.text + self.rodata + self.data
    }
    /// RAM taken by statics.
    pub fn static_ram(&self) -> u64 {
        self.data + self.bss
    }
}

/// A function of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct Function {
    /// Demangled name (hash suffix dropped).
    pub name: String,
    /// Address (Thumb bit cleared).
    pub addr: u64,
    /// Size (bytes).
    pub size: u64,
}

/// What the audit reads from one ELF.
#[derive(Debug, Clone, Default)]
pub struct Image {
    /// Section sizes.
    pub sections: Sections,
    /// Data symbols in RAM (name, bytes), largest first.
    pub statics: Vec<(String, u64)>,
    /// Functions by address.
    pub functions: Vec<Function>,
    /// Stack bytes per function address, from `.stack_sizes` (if the image has one).
    pub stack_sizes: HashMap<u64, u64>,
    /// Call edges (caller address → callee addresses), from BL and tail-call B.W.
    pub calls: HashMap<u64, Vec<u64>>,
    /// Functions containing an indirect call (BLX register).
    pub indirect: HashSet<u64>,
    /// Names of symbols that belong to a heap allocator, if any is linked.
    pub heap_symbols: Vec<String>,
    /// The u32 words of a named data symbol, read on request ([`Image::words_of`]).
    raw: Vec<u8>,
}

fn demangle(s: &str) -> String {
    format!("{:#}", rustc_demangle::demangle(s))
}

/// Why an image could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The ELF file.
        path: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not an ELF the reader understands (or a section of it is malformed).
    #[error("{}: {source}", path.display())]
    Elf {
        /// The ELF file.
        path: std::path::PathBuf,
        /// The ELF reader's error.
        #[source]
        source: object::Error,
    },
}

/// Reads `elf`.
pub fn read_image(elf: &Path) -> Result<Image, ImageError> {
    let path = || elf.to_path_buf();
    let bad = |source| ImageError::Elf {
        path: path(),
        source,
    };
    let data = std::fs::read(elf).map_err(|source| ImageError::Io {
        path: path(),
        source,
    })?;
    let file = object::File::parse(&*data).map_err(bad)?;
    let mut img = Image::default();
    let mut text_range = (0u64, 0u64, Vec::new());
    for s in file.sections() {
        let name = s.name().unwrap_or("");
        let size = s.size();
        match name {
            ".vector_table" | ".text" => img.sections.text += size,
            ".rodata" => img.sections.rodata += size,
            ".data" => img.sections.data += size,
            ".bss" | ".uninit" => img.sections.bss += size,
            ".stack_sizes" => {
                let d = s.data().map_err(bad)?;
                img.stack_sizes = parse_stack_sizes(d);
            }
            _ => {}
        }
        if name == ".text" {
            text_range = (s.address(), size, s.data().map_err(bad)?.to_vec());
        }
    }
    for sym in file.symbols() {
        let Ok(raw) = sym.name() else { continue };
        let name = demangle(raw);
        if name.contains("__rust_alloc")
            || name.contains("__rg_alloc")
            || name.contains("alloc::alloc")
        {
            img.heap_symbols.push(name.clone());
        }
        match sym.kind() {
            SymbolKind::Text if sym.size() > 0 => img.functions.push(Function {
                name,
                addr: sym.address() & !1,
                size: sym.size(),
            }),
            SymbolKind::Data if sym.size() > 0 && sym.address() >= 0x2000_0000 => {
                img.statics.push((name, sym.size()))
            }
            _ => {}
        }
    }
    img.functions.sort_by_key(|f| f.addr);
    img.functions.dedup_by_key(|f| f.addr);
    img.statics
        .sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let (base, _, code) = text_range;
    let starts: HashSet<u64> = img.functions.iter().map(|f| f.addr).collect();
    for f in &img.functions {
        let lo = f.addr.saturating_sub(base) as usize;
        let hi = (lo + f.size as usize).min(code.len());
        if lo >= hi || f.addr < base {
            continue;
        }
        let (edges, indirect) = decode_calls(&code[lo..hi], f.addr, f.size, &starts);
        if indirect {
            img.indirect.insert(f.addr);
        }
        img.calls.insert(f.addr, edges);
    }
    img.raw = data;
    Ok(img)
}

impl Image {
    /// The function named (prefix match on the demangled name without its hash).
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.functions
            .iter()
            .find(|f| f.name == name || f.name.starts_with(&format!("{name}::")))
    }

    /// The first `n` little-endian u32 words of the data symbol `name` (from its file bytes).
    pub fn words_of(&self, name: &str, n: usize) -> Option<Vec<u32>> {
        let file = object::File::parse(&*self.raw).ok()?;
        let sym = file.symbols().find(|s| s.name().ok() == Some(name))?;
        let sec = file.section_by_index(sym.section_index()?).ok()?;
        let d = sec.data().ok()?;
        let off = (sym.address() - sec.address()) as usize;
        let bytes = d.get(off..off + 4 * n)?;
        Some(
            bytes
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        )
    }
}

/// `.stack_sizes`: repeated (u32 function address, ULEB128 stack bytes).
pub fn parse_stack_sizes(d: &[u8]) -> HashMap<u64, u64> {
    let mut out = HashMap::new();
    let mut i = 0;
    while i + 4 <= d.len() {
        let addr = u32::from_le_bytes([d[i], d[i + 1], d[i + 2], d[i + 3]]) as u64 & !1;
        i += 4;
        let (mut v, mut shift) = (0u64, 0);
        while i < d.len() {
            let b = d[i];
            i += 1;
            v |= ((b & 0x7F) as u64) << shift;
            shift += 7;
            if b & 0x80 == 0 {
                break;
            }
        }
        out.insert(addr, v);
    }
    out
}

/// Branch target of a Thumb-2 BL (T1) / B.W (T4) pair at `pc`.
fn bl_target(pc: u64, hw1: u16, hw2: u16) -> u64 {
    let s = ((hw1 >> 10) & 1) as i64;
    let imm10 = (hw1 & 0x3FF) as i64;
    let j1 = ((hw2 >> 13) & 1) as i64;
    let j2 = ((hw2 >> 11) & 1) as i64;
    let imm11 = (hw2 & 0x7FF) as i64;
    let i1 = 1 - (j1 ^ s);
    let i2 = 1 - (j2 ^ s);
    let mut imm = (s << 24) | (i1 << 23) | (i2 << 22) | (imm10 << 12) | (imm11 << 1);
    if s == 1 {
        imm -= 1 << 25;
    }
    (pc as i64 + 4 + imm) as u64
}

/// Calls out of one function's code: BL targets, B.W targets outside the function (tail calls),
/// and whether a BLX through a register (an indirect call) occurs. Only targets that are function
/// starts count, so a literal pool decoded as code adds no edge unless it happens to hit one
/// (which can only over-estimate the bound).
pub fn decode_calls(code: &[u8], addr: u64, size: u64, starts: &HashSet<u64>) -> (Vec<u64>, bool) {
    let mut edges = Vec::new();
    let mut indirect = false;
    let mut i = 0;
    let hw = |k: usize| u16::from_le_bytes([code[k], code[k + 1]]);
    while i + 2 <= code.len() {
        let h1 = hw(i);
        let top = h1 >> 11;
        if (top == 0b11101 || top == 0b11110 || top == 0b11111) && i + 4 <= code.len() {
            let h2 = hw(i + 2);
            if top == 0b11110 {
                let pc = addr + i as u64;
                let is_bl = h2 & 0xD000 == 0xD000;
                let is_bw = h2 & 0xD000 == 0x9000;
                if is_bl || is_bw {
                    let t = bl_target(pc, h1, h2);
                    let outside = t < addr || t >= addr + size;
                    if starts.contains(&t) && (is_bl || outside) && !edges.contains(&t) {
                        edges.push(t);
                    }
                }
            }
            i += 4;
        } else {
            // BLX Rm: 0100 0111 1 Rm 000.
            if h1 & 0xFF87 == 0x4780 {
                indirect = true;
            }
            i += 2;
        }
    }
    (edges, indirect)
}

/// The worst stack path from a root.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StackBound {
    /// Bytes on the deepest path.
    pub bytes: u64,
    /// The path, root first (name, own frame bytes).
    pub path: Vec<(String, u64)>,
    /// Functions on reachable paths with no `.stack_sizes` entry (assembly intrinsics), taken as 0.
    pub unknown: Vec<String>,
    /// Reachable functions that make indirect calls (not followed).
    pub indirect: Vec<String>,
    /// A call cycle was found (recursion): the bound does not hold.
    pub recursive: bool,
}

/// Worst-case stack from `root` over the call graph.
pub fn stack_bound(img: &Image, root: u64) -> StackBound {
    fn walk(
        img: &Image,
        f: u64,
        memo: &mut HashMap<u64, (u64, Vec<u64>)>,
        on_path: &mut HashSet<u64>,
        seen: &mut HashSet<u64>,
        recursive: &mut bool,
    ) -> (u64, Vec<u64>) {
        if let Some(r) = memo.get(&f) {
            return r.clone();
        }
        if !on_path.insert(f) {
            *recursive = true;
            return (0, vec![]);
        }
        seen.insert(f);
        let own = img.stack_sizes.get(&f).copied().unwrap_or(0);
        let mut best = (0u64, Vec::new());
        for &c in img.calls.get(&f).map(Vec::as_slice).unwrap_or(&[]) {
            let r = walk(img, c, memo, on_path, seen, recursive);
            if r.0 > best.0 || best.1.is_empty() && !r.1.is_empty() && r.0 == best.0 {
                best = r;
            }
        }
        on_path.remove(&f);
        let mut path = vec![f];
        path.extend(best.1);
        let r = (own + best.0, path);
        memo.insert(f, r.clone());
        r
    }
    let mut memo = HashMap::new();
    let mut seen = HashSet::new();
    let mut recursive = false;
    let (bytes, path) = walk(
        img,
        root,
        &mut memo,
        &mut HashSet::new(),
        &mut seen,
        &mut recursive,
    );
    let name = |a: u64| {
        img.functions
            .iter()
            .find(|f| f.addr == a)
            .map_or_else(|| format!("{a:#x}"), |f| f.name.clone())
    };
    let mut unknown: Vec<String> = seen
        .iter()
        .filter(|a| !img.stack_sizes.contains_key(a))
        .map(|a| name(*a))
        .collect();
    unknown.sort();
    let mut indirect: Vec<String> = seen
        .iter()
        .filter(|a| img.indirect.contains(a))
        .map(|a| name(*a))
        .collect();
    indirect.sort();
    StackBound {
        bytes,
        path: path
            .iter()
            .map(|a| (name(*a), img.stack_sizes.get(a).copied().unwrap_or(0)))
            .collect(),
        unknown,
        indirect,
        recursive,
    }
}

/// One audited figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// Stable key (blessed expectations are keyed by it).
    pub key: String,
    /// What it is.
    pub label: String,
    /// The measurement.
    pub value: f64,
    /// Unit.
    pub unit: String,
    /// Upper limit, if any.
    pub budget: Option<f64>,
    /// Exceeding the budget fails the audit (reference target); otherwise it is reported only.
    pub gated: bool,
    /// Allowed relative drift from the blessed value.
    pub tolerance: f64,
}

/// The verdict on one figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The figure.
    pub figure: Figure,
    /// The blessed value, if any.
    pub blessed: Option<f64>,
    /// Within budget (or no budget).
    pub within_budget: bool,
    /// Within tolerance of the blessed value.
    pub within_tolerance: bool,
}

impl Verdict {
    /// The figure fails the audit.
    pub fn fails(&self) -> bool {
        (self.figure.gated && !self.within_budget) || !self.within_tolerance
    }
}

/// The instruction counts' resolution: one SysTick tick of the emulated core (the audit prints the
/// calibrated 40 instructions per tick). Runs of the same image differ by a tick, which on a
/// ~760-instruction servo tick is more than the 3 % tolerance, so a count within one tick of its
/// blessed value is within tolerance.
pub const INSTR_RESOLUTION: f64 = 40.0;

/// Judges figures against budgets and the blessed values.
pub fn judge(figures: &[Figure], blessed: &BTreeMap<String, f64>) -> Vec<Verdict> {
    figures
        .iter()
        .map(|f| {
            let b = blessed.get(&f.key).copied();
            let within_budget = f.budget.is_none_or(|lim| f.value <= lim);
            let within_tolerance = match b {
                Some(0.0) => f.value == 0.0,
                Some(b) => {
                    let slack = if f.unit == "instr" {
                        INSTR_RESOLUTION
                    } else {
                        0.0
                    };
                    (f.value - b).abs() <= (f.tolerance * b.abs()).max(slack)
                }
                None => false,
            };
            Verdict {
                figure: f.clone(),
                blessed: b,
                within_budget,
                within_tolerance,
            }
        })
        .collect()
}

fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        let s = format!("{}", v as i64);
        // Thin-space thousands separators.
        let neg = s.starts_with('-');
        let digits: Vec<char> = s.trim_start_matches('-').chars().collect();
        let mut out = String::new();
        for (i, c) in digits.iter().enumerate() {
            if i > 0 && (digits.len() - i).is_multiple_of(3) {
                out.push(' ');
            }
            out.push(*c);
        }
        if neg { format!("-{out}") } else { out }
    } else {
        format!("{v:.3}")
    }
}

/// The report's table rows.
pub fn markdown_table(verdicts: &[Verdict]) -> String {
    let mut s = String::from(
        "| figure | value | budget | blessed (tolerance) | verdict |\n|---|---:|---:|---:|---|\n",
    );
    for v in verdicts {
        let f = &v.figure;
        let budget = f.budget.map_or("—".to_string(), |b| {
            format!(
                "{} {}{}",
                fmt_num(b),
                f.unit,
                if f.gated { "" } else { " (not gated)" }
            )
        });
        let blessed = v.blessed.map_or("none".to_string(), |b| {
            format!("{} (±{:.0} %)", fmt_num(b), 100.0 * f.tolerance)
        });
        let verdict = match (v.within_budget, v.within_tolerance) {
            (true, true) => "ok".to_string(),
            (false, t) => format!(
                "**over budget**{}{}",
                if f.gated { " (fails)" } else { " (reported)" },
                if t { "" } else { "; drifted" }
            ),
            (true, false) => "**drifted from blessed** (fails)".to_string(),
        };
        s.push_str(&format!(
            "| {} | {} {} | {} | {} | {} |\n",
            f.label,
            fmt_num(f.value),
            f.unit,
            budget,
            blessed,
            verdict
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bl_targets_decode_forward_and_backward() {
        // `bl` +0x1668 from 0xdf4c (llvm-objdump: f001 fb34 → 0xf5b8).
        assert_eq!(bl_target(0xdf4c, 0xf001, 0xfb34), 0xf5b8);
        // `bl` −0xb496 from 0x1aa4a (f7f4 fdb5 → 0xf5b8).
        assert_eq!(bl_target(0x1aa4a, 0xf7f4, 0xfdb5), 0xf5b8);
    }

    #[test]
    fn stack_sizes_parse_uleb128() {
        let d = [0x01, 0x10, 0, 0, 0x08, 0x00, 0x20, 0, 0, 0xE5, 0x8E, 0x26];
        let m = parse_stack_sizes(&d);
        assert_eq!(m[&0x1000], 8);
        assert_eq!(m[&0x2000], 624_485);
    }

    #[test]
    fn the_bound_is_the_deepest_path_and_recursion_is_flagged() {
        let mut img = Image::default();
        for (a, n) in [(0x10, "root"), (0x20, "a"), (0x30, "b"), (0x40, "c")] {
            img.functions.push(Function {
                name: n.into(),
                addr: a,
                size: 4,
            });
        }
        img.stack_sizes = [(0x10, 8), (0x20, 100), (0x30, 16), (0x40, 64)].into();
        img.calls = [(0x10, vec![0x20, 0x30]), (0x30, vec![0x40])].into();
        let b = stack_bound(&img, 0x10);
        assert_eq!(b.bytes, 108);
        assert_eq!(b.path[1].0, "a");
        assert!(!b.recursive);
        img.stack_sizes.insert(0x20, 10);
        assert_eq!(stack_bound(&img, 0x10).bytes, 88, "root → b → c");
        img.calls.insert(0x40, vec![0x10]);
        assert!(stack_bound(&img, 0x10).recursive);
    }

    #[test]
    fn instruction_counts_may_differ_by_one_systick_tick() {
        let f = |v: f64| Figure {
            key: "k".into(),
            label: "l".into(),
            value: v,
            unit: "instr".into(),
            budget: None,
            gated: false,
            tolerance: 0.03,
        };
        let blessed: BTreeMap<String, f64> = [("k".to_string(), 800.0)].into();
        assert!(!judge(&[f(760.0)], &blessed)[0].fails(), "one tick");
        assert!(judge(&[f(720.0)], &blessed)[0].fails(), "two ticks");
    }

    #[test]
    fn verdicts_fail_on_gated_budget_and_on_drift_only() {
        let f = |v: f64, budget: f64, gated: bool| Figure {
            key: "k".into(),
            label: "l".into(),
            value: v,
            unit: "".into(),
            budget: Some(budget),
            gated,
            tolerance: 0.05,
        };
        let blessed: BTreeMap<String, f64> = [("k".to_string(), 100.0)].into();
        assert!(!judge(&[f(104.0, 200.0, true)], &blessed)[0].fails());
        assert!(
            judge(&[f(106.0, 200.0, true)], &blessed)[0].fails(),
            "drift"
        );
        assert!(
            judge(&[f(101.0, 90.0, true)], &blessed)[0].fails(),
            "over a gated budget"
        );
        assert!(
            !judge(&[f(101.0, 90.0, false)], &blessed)[0].fails(),
            "reported only"
        );
        assert!(
            judge(&[f(101.0, 200.0, true)], &BTreeMap::new())[0].fails(),
            "never blessed"
        );
    }
}
