#!/usr/bin/env python3
"""Exports a CLIP model's image and text towers to ONNX for the `clip` perception backend.

Run where the weights can be downloaded (not on the project's offline CI machines):

    pip install torch transformers onnx
    python3 export_clip.py openai/clip-vit-base-patch32 OUT_DIR

Writes OUT_DIR/{image_encoder.onnx, text_encoder.onnx, tokenizer.json, clip.json} with the
inputs and outputs `services/perception/src/clip.rs` documents: the image tower returns the
projected image embedding and the projected patch tokens (for the relevance map), the text
tower the projected text embedding.
"""
import json
import os
import sys

import torch
from transformers import CLIPModel, CLIPTokenizerFast

name, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
model = CLIPModel.from_pretrained(name).eval()
tok = CLIPTokenizerFast.from_pretrained(name)
size = model.config.vision_config.image_size
patch = model.config.vision_config.patch_size


class Image(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, pixel_values):
        v = self.m.vision_model(pixel_values=pixel_values)
        pooled = self.m.visual_projection(v.pooler_output)
        tokens = self.m.vision_model.post_layernorm(v.last_hidden_state[:, 1:, :])
        return pooled, self.m.visual_projection(tokens)


class Text(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, input_ids, attention_mask):
        t = self.m.text_model(input_ids=input_ids, attention_mask=attention_mask)
        return self.m.text_projection(t.pooler_output)


torch.onnx.export(Image(model), (torch.zeros(1, 3, size, size),), os.path.join(out, "image_encoder.onnx"),
                  input_names=["pixel_values"], output_names=["image_embeds", "patch_embeds"], opset_version=17)
ids = tok(["a photo of a person"], return_tensors="pt")
torch.onnx.export(Text(model), (ids["input_ids"], ids["attention_mask"]), os.path.join(out, "text_encoder.onnx"),
                  input_names=["input_ids", "attention_mask"], output_names=["text_embeds"],
                  dynamic_axes={"input_ids": {1: "L"}, "attention_mask": {1: "L"}}, opset_version=17)
tok.backend_tokenizer.save(os.path.join(out, "tokenizer.json"))
json.dump({"image_size": size, "mean": [0.4815, 0.4578, 0.4082], "std": [0.2686, 0.2613, 0.2758],
           "context_length": 77, "logit_scale": float(model.logit_scale.exp()), "patch_grid": size // patch},
          open(os.path.join(out, "clip.json"), "w"))
print(out)
