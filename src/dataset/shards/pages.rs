//! The data pages of numeric list columns (`theta`, `offsets`, embeddings), encoded here.
//!
//! Polars' general nested encoder walks every value to find its repetition and definition
//! levels (13% of a 10,000-file build's CPU, bench/README.md). A list column without nulls
//! has its levels in runs: each row is one 0 then n-1 ones, and every value is defined. So
//! each page here holds whole rows, its levels as RLE runs (two per row), its values plain
//! and their minimum and maximum. Every other column, and a list that has a null, goes
//! through polars' encoder.

use polars_arrow::array::{Array, ListArray, PrimitiveArray};
use polars_arrow::datatypes::ArrowDataType;
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::page::{DataPage, DataPageHeader, DataPageHeaderV1};
use polars_parquet::parquet::schema::Repetition;
use polars_parquet::parquet::schema::types::PrimitiveType;
use polars_parquet::parquet::statistics::PrimitiveStatistics;
use polars_parquet::write::{Descriptor, Encoding, Page, ParquetType};

/// Values per page, in bytes (polars' default page size); a page holds at least one row.
const PAGE_BYTES: usize = 1 << 20;

/// The pages of `array` (a column of `type_`), one by one, when it is a list of f32, f64 or
/// i32 with no null list and no null item; `None` for any other column.
#[must_use]
pub fn list_pages<'a>(
    array: &'a dyn Array,
    type_: &'a ParquetType,
) -> Option<Box<dyn Iterator<Item = Page> + 'a>> {
    let list = array.as_any().downcast_ref::<ListArray<i64>>()?;
    if list.null_count() > 0 || list.values().null_count() > 0 {
        return None;
    }
    let (leaf, levels) = leaf_levels(type_)?;
    let values = list.values().as_any();
    let offsets = list.offsets().as_slice();
    Some(match list.values().dtype() {
        ArrowDataType::Float32 => pages::<f32>(values.downcast_ref()?, offsets, leaf, levels),
        ArrowDataType::Float64 => pages::<f64>(values.downcast_ref()?, offsets, leaf, levels),
        ArrowDataType::Int32 => pages::<i32>(values.downcast_ref()?, offsets, leaf, levels),
        _ => return None,
    })
}

/// The definition levels of a list column: of an empty list, and of a value.
#[derive(Clone, Copy)]
struct Levels {
    empty: u32,
    value: u32,
}

/// The leaf of a list-of-primitive schema (`list` group, repeated group, item) and its
/// definition levels; `None` for any other shape.
fn leaf_levels(type_: &ParquetType) -> Option<(&PrimitiveType, Levels)> {
    let defined =
        |t: &ParquetType| u32::from(t.get_field_info().repetition != Repetition::Required);
    let ParquetType::GroupType { fields, .. } = type_ else {
        return None;
    };
    let [repeated @ ParquetType::GroupType { fields: items, .. }] = fields.as_slice() else {
        return None;
    };
    let [leaf @ ParquetType::PrimitiveType(primitive)] = items.as_slice() else {
        return None;
    };
    if repeated.get_field_info().repetition != Repetition::Repeated {
        return None;
    }
    let empty = defined(type_);
    Some((
        primitive,
        Levels {
            empty,
            value: empty + 1 + defined(leaf),
        },
    ))
}

/// A list item: an Arrow value that Parquet stores as itself.
trait Item:
    polars_arrow::types::NativeType + polars_parquet::parquet::types::NativeType + PartialOrd
{
}

impl<T> Item for T where
    T: polars_arrow::types::NativeType + polars_parquet::parquet::types::NativeType + PartialOrd
{
}

/// The pages of the rows that `offsets` cut from `values`, each made when it is asked for.
fn pages<'a, T: Item>(
    values: &'a PrimitiveArray<T>,
    offsets: &'a [i64],
    leaf: &'a PrimitiveType,
    levels: Levels,
) -> Box<dyn Iterator<Item = Page> + 'a> {
    let size = std::mem::size_of::<T>() as i64;
    let mut ends = Vec::new();
    let mut first = 0;
    for row in 1..offsets.len() {
        if (offsets[row] - offsets[first]) * size >= PAGE_BYTES as i64 || row + 1 == offsets.len() {
            ends.push((first, row));
            first = row;
        }
    }
    let values = values.values().as_slice();
    Box::new(
        ends.into_iter()
            .map(move |(first, last)| page(values, &offsets[first..=last], levels, leaf.clone())),
    )
}

/// One V1 data page of whole rows: repetition levels, definition levels (each a 4-byte
/// length then RLE runs), then the values, plain.
fn page<T: Item>(values: &[T], offsets: &[i64], levels: Levels, primitive: PrimitiveType) -> Page {
    let (mut rep, mut def) = (
        Runs::new(level_bytes(1)),
        Runs::new(level_bytes(levels.value)),
    );
    for row in offsets.windows(2) {
        match (row[1] - row[0]) as usize {
            0 => {
                rep.push(0, 1);
                def.push(levels.empty, 1);
            }
            n => {
                rep.push(0, 1);
                rep.push(1, n - 1);
                def.push(levels.value, n);
            }
        }
    }
    let (start, end) = (offsets[0] as usize, offsets[offsets.len() - 1] as usize);
    let num_values = rep.levels;
    let mut buffer = Vec::with_capacity((end - start) * std::mem::size_of::<T>() + 64);
    rep.write_to(&mut buffer);
    def.write_to(&mut buffer);
    let values = &values[start..end];
    // Plain encoding is the values' little-endian bytes: their memory (src/lib.rs).
    buffer.extend_from_slice(bytemuck::cast_slice(values));
    let (min, max) = match values.first() {
        Some(&v) => {
            let (lo, hi) = values.iter().fold((v, v), |(lo, hi), &v| {
                (if v < lo { v } else { lo }, if v > hi { v } else { hi })
            });
            (Some(lo), Some(hi))
        }
        None => (None, None),
    };
    let statistics = PrimitiveStatistics {
        primitive_type: primitive.clone(),
        null_count: Some(0),
        distinct_count: None,
        min_value: min,
        max_value: max,
    };
    let header = DataPageHeaderV1 {
        num_values: num_values as i32,
        encoding: Encoding::Plain.into(),
        definition_level_encoding: Encoding::Rle.into(),
        repetition_level_encoding: Encoding::Rle.into(),
        statistics: Some(statistics.serialize()),
    };
    Page::Data(DataPage::new(
        DataPageHeader::V1(header),
        CowBuffer::Owned(buffer),
        Descriptor {
            primitive_type: primitive,
            max_def_level: 0,
            max_rep_level: 0,
        },
        offsets.len() - 1,
    ))
}

/// Bytes that hold one level value in an RLE run (Parquet: the bit width rounded up).
fn level_bytes(max: u32) -> usize {
    (32 - max.leading_zeros()).div_ceil(8) as usize
}

/// Levels as RLE runs of the Parquet hybrid encoding: each run its length (times two, as
/// a varint) and its value in `width` bytes; equal neighbours merged.
struct Runs {
    width: usize,
    runs: Vec<(u32, usize)>,
    levels: usize,
}

impl Runs {
    fn new(width: usize) -> Runs {
        Runs {
            width,
            runs: Vec::new(),
            levels: 0,
        }
    }

    fn push(&mut self, level: u32, count: usize) {
        if count == 0 {
            return;
        }
        self.levels += count;
        match self.runs.last_mut() {
            Some((l, n)) if *l == level => *n += count,
            _ => self.runs.push((level, count)),
        }
    }

    /// Appends the runs with their 4-byte little-endian length (a V1 page's levels).
    fn write_to(&self, buffer: &mut Vec<u8>) {
        let at = buffer.len();
        buffer.extend_from_slice(&[0; 4]);
        for &(level, count) in &self.runs {
            let mut header = (count as u64) << 1;
            while header >= 0x80 {
                buffer.push((header as u8) | 0x80);
                header >>= 7;
            }
            buffer.push(header as u8);
            buffer.extend_from_slice(&level.to_le_bytes()[..self.width]);
        }
        let length = (buffer.len() - at - 4) as u32;
        buffer[at..at + 4].copy_from_slice(&length.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use polars::prelude::*;

    use super::super::{read_parquet, write_parquet};

    fn list<T: PolarsNumericType>(name: &str, rows: &[Vec<T::Native>]) -> Column {
        let mut b = ListPrimitiveChunkedBuilder::<T>::new(
            name.into(),
            rows.len(),
            rows.iter().map(Vec::len).sum(),
            T::get_static_dtype(),
        );
        for r in rows {
            b.append_slice(r);
        }
        b.finish().into_series().into()
    }

    #[test]
    fn numeric_lists_read_back_as_written_across_pages_and_row_groups() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lists.parquet");
        // 5000 rows (two row groups); row 3 is empty, row 7 alone fills more than a page.
        let sizes = |i: usize| match i {
            3 => 0,
            7 => 300_000,
            _ => i % 50 + 1,
        };
        let f32s: Vec<Vec<f32>> = (0..5000)
            .map(|i| {
                (0..sizes(i))
                    .map(|k| (i * 7 + k) as f32 * 0.25 - 9.0)
                    .collect()
            })
            .collect();
        let f64s: Vec<Vec<f64>> = (0..5000).map(|i| vec![i as f64 / 3.0; i % 4]).collect();
        let i32s: Vec<Vec<i32>> = (0..5000).map(|i| vec![i - 7; 2]).collect();
        // A list with a null item is left to polars' encoder.
        let nullable = Column::new(
            "nullable".into(),
            (0..5000)
                .map(|i| Series::new("".into(), [Some(i as f32), None]))
                .collect::<Vec<_>>(),
        );
        let df = DataFrame::new_infer_height(vec![
            Column::new(
                "id".into(),
                (0..5000).map(|i| format!("c{i}")).collect::<Vec<_>>(),
            ),
            list::<Float32Type>("theta", &f32s),
            list::<Float64Type>("start", &f64s),
            list::<Int32Type>("parents", &i32s),
            nullable,
        ])
        .unwrap();
        write_parquet(&path, &df).unwrap();
        let back = read_parquet(&path, None).unwrap();
        assert!(back.equals_missing(&df));
        let types =
            polars_parquet::write::to_parquet_schema(&df.schema().to_arrow(CompatLevel::newest()))
                .unwrap();
        let arrays = df.rechunk_to_arrow(CompatLevel::newest());
        let pages = |c: usize| {
            super::list_pages(arrays[c].as_ref(), &types.fields()[c]).map(Iterator::count)
        };
        // Theta: a page ends with the row that fills 1 MiB (row 7), the rest in a second.
        assert_eq!(pages(1), Some(2));
        assert_eq!(pages(4), None);
        assert_eq!(pages(0), None);
    }
}
