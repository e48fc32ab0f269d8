#!/usr/bin/env python3
"""Writes a tiny CLIP-style model folder for tests (needs only the `onnx` package):

  image_encoder.onnx  pixel_values [1,3,8,8] -> image_embeds [1,3], patch_embeds [1,4,3]
  text_encoder.onnx   input_ids [1,L] int64, attention_mask [1,L] int64 -> text_embeds [1,3]
  tokenizer.json      a word-level Hugging Face tokenizer
  clip.json           image size, normalisation, context length, logit scale

The "vision" is the mean colour (centred) of the whole image and of each 4x4 patch; the "text"
is the mean of word vectors in which colour words point along the same axes. So a white image
matches "white" better than "red" — enough to test the real loading, tokenising, embedding,
scoring and relevance-map code with a model small enough to generate in a test.
"""
import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

out = sys.argv[1]
os.makedirs(out, exist_ok=True)

# Image encoder: pixel_values are CLIP-normalised: undo with mean 0.5 / std 0.5 -> [0,1], centre.
img_nodes = [
    helper.make_node("ReduceMean", ["pixel_values", "axes_hw"], ["mean"], keepdims=0),  # [1,3]
    helper.make_node("Identity", ["mean"], ["image_embeds"]),
    # Patches: reshape [1,3,8,8] -> [1,3,2,4,2,4] -> mean over (3,5) -> [1,3,2,2] -> [1,3,4] -> [1,4,3]
    helper.make_node("Reshape", ["pixel_values", "shape6"], ["p6"]),
    helper.make_node("ReduceMean", ["p6", "axes_p"], ["pm"], keepdims=0),
    helper.make_node("Reshape", ["pm", "shape3"], ["p3"]),
    helper.make_node("Transpose", ["p3"], ["patch_embeds"], perm=[0, 2, 1]),
]
inits = [
    numpy_helper.from_array(np.array([2, 3], dtype=np.int64), "axes_hw"),
    numpy_helper.from_array(np.array([1, 3, 2, 4, 2, 4], dtype=np.int64), "shape6"),
    numpy_helper.from_array(np.array([3, 5], dtype=np.int64), "axes_p"),
    numpy_helper.from_array(np.array([1, 3, 4], dtype=np.int64), "shape3"),
]
g = helper.make_graph(
    img_nodes, "tiny_image",
    [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, [1, 3, 8, 8])],
    [helper.make_tensor_value_info("image_embeds", TensorProto.FLOAT, [1, 3]),
     helper.make_tensor_value_info("patch_embeds", TensorProto.FLOAT, [1, 4, 3])],
    inits,
)
onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 18)], ir_version=9), os.path.join(out, "image_encoder.onnx"))

words = ["[UNK]", "[PAD]", "a", "photo", "of", "person", "wearing", "shirt", "with", "hair",
         "white", "black", "red", "green", "blue", "yellow"]
vec = {"white": (1, 1, 1), "black": (-1, -1, -1), "red": (1, -1, -1), "green": (-1, 1, -1),
       "blue": (-1, -1, 1), "yellow": (1, 1, -1)}
table = np.array([vec.get(w, (0, 0, 0)) for w in words], dtype=np.float32) * 4.0
text_nodes = [
    helper.make_node("Gather", ["table", "input_ids"], ["emb"], axis=0),  # [1,L,3]
    helper.make_node("Cast", ["attention_mask"], ["maskf"], to=TensorProto.FLOAT),
    helper.make_node("Unsqueeze", ["maskf", "axis2"], ["mask3"]),
    helper.make_node("Mul", ["emb", "mask3"], ["masked"]),
    helper.make_node("ReduceSum", ["masked", "axis1"], ["text_embeds"], keepdims=0),
]
g = helper.make_graph(
    text_nodes, "tiny_text",
    [helper.make_tensor_value_info("input_ids", TensorProto.INT64, [1, "L"]),
     helper.make_tensor_value_info("attention_mask", TensorProto.INT64, [1, "L"])],
    [helper.make_tensor_value_info("text_embeds", TensorProto.FLOAT, [1, 3])],
    [numpy_helper.from_array(table, "table"),
     numpy_helper.from_array(np.array([2], dtype=np.int64), "axis2"),
     numpy_helper.from_array(np.array([1], dtype=np.int64), "axis1")],
)
onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 18)], ir_version=9), os.path.join(out, "text_encoder.onnx"))

tokenizer = {
    "version": "1.0", "truncation": None, "padding": None, "added_tokens": [],
    "normalizer": {"type": "Lowercase"}, "pre_tokenizer": {"type": "Whitespace"},
    "post_processor": None, "decoder": None,
    "model": {"type": "WordLevel", "vocab": {w: i for i, w in enumerate(words)}, "unk_token": "[UNK]"},
}
json.dump(tokenizer, open(os.path.join(out, "tokenizer.json"), "w"))
json.dump({"image_size": 8, "mean": [0.5, 0.5, 0.5], "std": [0.5, 0.5, 0.5], "context_length": 16,
           "logit_scale": 10.0, "patch_grid": 2}, open(os.path.join(out, "clip.json"), "w"))
print(out)
