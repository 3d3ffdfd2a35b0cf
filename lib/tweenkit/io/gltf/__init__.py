"""glTF: the document, reading, writing, the pygltflib model, accessors, the glTF order, scenes."""
