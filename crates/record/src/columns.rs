//! Component columns built straight from flat buffers: the SDK's archetype builders convert
//! element by element (about 50 ns a vertex), which made the limb's frames and the series most
//! of a lumped run's recording; an Arrow array over the same buffer is one copy. Each column has
//! exactly the Arrow type of its component (taken from the component itself), so the viewer
//! reads it as if the builder had made it; `tests` compare the two.

use crate::error::RecordError;
use rerun::external::arrow::array::{
    ArrayRef, FixedSizeListArray, Float32Array, Float64Array, UInt32Array,
};
use rerun::external::arrow::datatypes::DataType;
use rerun::{ComponentDescriptor, Loggable, SerializedComponentBatch, SerializedComponentColumn};
use std::sync::Arc;

/// `[x, y, z]` points as a `Position3D` array.
pub fn positions(points: &[[f32; 3]]) -> Result<ArrayRef, RecordError> {
    let DataType::FixedSizeList(field, 3) = rerun::components::Position3D::arrow_datatype() else {
        return Err(RecordError::stream("Position3D is not a list of three"));
    };
    let flat: Vec<f32> = points.iter().flatten().copied().collect();
    Ok(Arc::new(
        FixedSizeListArray::try_new(field, 3, Arc::new(Float32Array::from(flat)), None)
            .map_err(RecordError::stream)?,
    ))
}

/// RGBA colours as a `Color` array (0xRRGGBBAA).
pub fn colours(rgba: &[[u8; 4]]) -> ArrayRef {
    Arc::new(UInt32Array::from_iter_values(
        rgba.iter().map(|c| u32::from_be_bytes(*c)),
    ))
}

/// Values as a `Scalar` array.
pub fn scalars(values: Vec<f64>) -> ArrayRef {
    Arc::new(Float64Array::from(values))
}

/// `array` as the column of `descriptor`, in rows of `lengths`.
pub fn column(
    array: ArrayRef,
    descriptor: ComponentDescriptor,
    lengths: impl IntoIterator<Item = usize>,
) -> Result<SerializedComponentColumn, RecordError> {
    SerializedComponentBatch::new(array, descriptor)
        .partitioned(lengths)
        .map_err(RecordError::stream)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rerun::{AsComponents, Mesh3D, Scalars};

    /// The array the SDK's builder makes for `descriptor` in `archetype`.
    fn built(archetype: &dyn AsComponents, descriptor: &ComponentDescriptor) -> ArrayRef {
        archetype
            .as_serialized_batches()
            .into_iter()
            .find(|b| &b.descriptor == descriptor)
            .expect("the builder sets it")
            .array
    }

    #[test]
    fn the_flat_columns_equal_the_builders_arrays() {
        let points = [[1.0f32, 2.0, 3.0], [-4.5, 0.0, 1e-3]];
        let rgba = [[1u8, 2, 3, 255], [250, 128, 0, 7]];
        let mesh = Mesh3D::update_fields()
            .with_vertex_positions(points)
            .with_vertex_colors(rgba);
        assert_eq!(
            &positions(&points).unwrap(),
            &built(&mesh, &Mesh3D::descriptor_vertex_positions())
        );
        assert_eq!(
            &colours(&rgba),
            &built(&mesh, &Mesh3D::descriptor_vertex_colors())
        );
        let values = vec![0.5, -2.0, 7.25];
        assert_eq!(
            &scalars(values.clone()),
            &built(&Scalars::new(values), &Scalars::descriptor_scalars())
        );
    }
}
